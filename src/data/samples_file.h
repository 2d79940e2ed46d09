// The samples file (samples.h) as an object: creation with the fixed layout, opening with
// validation, row-range reads and writes (internal to lcol_data).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "data/h5.h"
#include "data/samples.h"

namespace lcol {

// Rows [begin, begin + n) of a file (file rows, not run indices).
struct SampleRows {
  MatrixXfR zall, domain_energy, vertex_energy;  // vertex_energy: rows of the range below S
  Eigen::VectorXf clearance;                     // n when the file has /clearance, else empty
  // n x contact_row_bytes(R) when the file has /contacts, else empty.
  Eigen::Matrix<std::uint8_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> contacts;
  Eigen::VectorXd energy;
  Eigen::VectorXi pairs;
  std::vector<std::uint8_t> colliding;
  void resize(std::int64_t n, int L, int K);
};

class SamplesFile {
 public:
  // Creates PATH.tmp with every dataset allocated (rows = info.rows), writes the attributes
  // and returns it open for writing; commit() closes and renames it to PATH.
  static SamplesFile create(const std::string& path, const SamplesInfo& info);
  // Opens an existing file (read-only or read-write) and reads its attributes and `done`.
  static SamplesFile open(const std::string& path, bool write);

  const SamplesInfo& info() const { return info_; }
  const std::string& path() const { return path_; }
  // Rows of vertex_energy in this file (the file's samples below S).
  std::int64_t vertex_energy_rows() const;

  // Writes rows [begin, begin + rows.n) (not their done flags).
  void write_rows(std::int64_t begin, const SampleRows& rows);
  // Sets done[begin, end) = 1.
  void mark_done(std::int64_t begin, std::int64_t end);
  // Sets done[begin, end) = 0 (codes files: rows a resumed run rewrites).
  void clear_done(std::int64_t begin, std::int64_t end);
  void read_rows(std::int64_t begin, std::int64_t n, SampleRows& rows, bool vertex_energy) const;
  std::vector<std::uint8_t> read_done() const;
  void flush();
  // Closes the file; for a created file renames PATH.tmp to PATH.
  void commit();

  SamplesFile(SamplesFile&&) noexcept = default;
  SamplesFile& operator=(SamplesFile&&) noexcept = default;
  ~SamplesFile();

 private:
  SamplesFile() = default;
  void open_datasets();
  std::string path_, tmp_;  // tmp_ non-empty while a created file is not committed
  SamplesInfo info_;
  h5::Id file_;
  h5::Id zall_, domain_, energy_, pairs_, colliding_, done_, vertex_, clearance_, contacts_;
};

// The attributes a run with these parameters has; throws InvalidArgument on bad options.
SamplesInfo expected_info(const AugmentOptions& o, int latent_dim, int z0, int vertices,
                          const std::string& fingerprint);
// Contact regions R of a samples file: 1 <= R <= min(vertices, kMaxContactRegions) (R (R + 1)
// fits an int, as contacts.h computes the type count); InvalidArgument("<context>: ...") otherwise.
inline constexpr int kMaxContactRegions = 46340;
void check_contact_regions(int regions, int vertices, const std::string& context);
// "" when a and b have the same attributes (except `first` when ignore_first), else what
// differs ("seed 3 vs 4").
std::string attribute_difference(const SamplesInfo& a, const SamplesInfo& b, bool ignore_first);

}  // namespace lcol
