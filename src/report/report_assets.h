// Static parts of the HTML report page (report_assets.cpp): the style sheet, the error hook
// that runs first in <head>, and the viewer script (three.js r147 classic build, no modules:
// the page must work from file://).
//
// Page state for tests and tools, on <html>: data-lcol-status = "loading" | "ok" (every 3D
// view drew its first frame and no script error happened) | "no-viewer" (three.js was not
// bundled) | "error"; data-lcol-errors = the script errors, " | "-separated;
// data-lcol-pixels-<view> = pixels of that view's first frame that differ from the
// background (sampled every 4th pixel in both directions). document.title gets the suffix
// " [rendered]" once the status is "ok".
#pragma once

namespace lcol {

extern const char* const kReportCss;
extern const char* const kReportErrorHook;
extern const char* const kReportJs;

}  // namespace lcol
