// `lcollision report --run DIR [--out DIR/report] [--poses 8] [--three DIR]`: the offline
// HTML report of a run folder (src/report/html_report.h): DIR/report/index.html with the 3D
// before/after views of resolved poses, the domain decomposition, the evaluation against the
// paper, the response histograms and the timing. Every run file is optional; the page says
// what is missing.
#include <cstdio>
#include <filesystem>

#include "cli_checks.h"
#include "commands.h"
#include "report/html_report.h"

namespace lcol::cli {
namespace {

struct ReportCliOptions {
  ReportOptions report;
  bool quiet = false;
};

void run_report(ReportCliOptions o) {
  if (o.report.three_dir.empty()) o.report.three_dir = bundled_three_dir();
  const ReportSummary s = write_report(o.report);
  for (const std::string& w : s.warnings) std::fprintf(stderr, "lcollision: warning: %s\n", w.c_str());
  if (!s.viewer)
    std::fprintf(stderr, "lcollision: warning: 3D viewer unavailable: %s\n", s.viewer_note.c_str());
  if (o.quiet) return;
  std::printf("wrote %s (%d resolved poses in the 3D view%s, %zu run files used", s.index.c_str(),
              s.poses_shown, s.domain_vertices ? ", domains" : "", s.found.size());
  if (!s.missing.empty()) {
    std::printf("; missing:");
    for (size_t i = 0; i < s.missing.size(); ++i) std::printf("%s %s", i ? "," : "", s.missing[i].c_str());
  }
  std::printf(")\n");
}

}  // namespace

void register_report(CLI::App& app) {
  auto o = std::make_shared<ReportCliOptions>();
  CLI::App* r = app.add_subcommand(
      "report",
      "Offline HTML report of a run folder (RUN/report/index.html): 3D before/after views of "
      "resolved poses with the colliding triangles, domains (Figure 2), evaluation against the "
      "paper (Tables 1-3), Figures 4 and 5, confusion matrix; opens from file:// with no network");
  r->add_option("--run", o->report.run, "run folder (run.json, evaluate.json, resolve/, domains.ply, ...)")
      ->required();
  r->add_option("--out", o->report.out, "output folder (default: RUN/report)");
  r->add_option("--poses", o->report.max_poses, "resolved poses in the 3D view")
      ->capture_default_str()
      ->check(cli::non_negative_integer());
  r->add_option("--three", o->report.three_dir,
                "three.js npm package folder (default: the one installed at build time)");
  r->add_option("--active", o->report.active,
                "an `lcollision active` state file (DETECTOR.active.json; repeatable) for the active-learning "
                "section, beside the run folder's own *.active.json");
  r->add_option("--uniform", o->report.uniform,
                "LABELS:FILE (repeatable): `lcollision evaluate --json` of a detector trained on LABELS uniform "
                "exact labels, on the active runs' test set: the baseline of the active-learning plots");
  r->add_flag("--quiet", o->quiet, "print nothing but warnings");
  r->callback([o] { run_report(*o); });
}

}  // namespace lcol::cli
