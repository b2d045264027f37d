#include "common/io/cgats.h"

#include <cmath>
#include <sstream>

#include "common/cli/cli_util.h"
#include "common/core/errors.h"
#include "common/core/input_file.h"
#include "common/core/text.h"
#include "common/io/whole_file.h"

namespace filmcolor {
namespace {

// A CIE table at 1 nm over 300–830 nm is about 30 kB; 16 MiB is far above
// any spectral file this reader is meant for.
constexpr std::uint64_t kMaxCieFileBytes = std::uint64_t{16} << 20;

double ParseNumber(const std::string& token, const std::string& path, std::size_t line_no) {
  const std::optional<double> v = ParseWholeNumber(token);
  if (!v || !std::isfinite(*v))
    throw InputError(path + ":" + std::to_string(line_no) + ": expected a number, found '" + token + "'");
  return *v;
}

}  // namespace

CgatsSpectralFile ReadCgatsSpectral(const std::string& path, const std::string& missing_hint) {
  // Read whole within a size limit: a device or an endless pipe named as a
  // CIE file is refused at the limit, not read into memory without end.
  if (const std::string problem = InputFileProblem(path); !problem.empty())
    throw InputError(path + ": cannot open CIE data file: it " + problem + " (" + missing_hint + ")");
  std::istringstream in(
      ReadWholeFile(path, "the CIE data file", kMaxCieFileBytes, "the size limit of a CIE data file"));
  CgatsSpectralFile out;
  out.path = path;
  enum class Section { kHeader, kFormat, kData } section = Section::kHeader;
  std::string line;
  std::size_t line_no = 0;
  long declared_sets = -1;
  bool saw_data_end = false;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream is(line);
    std::string first;
    if (!(is >> first)) continue;
    if (first == "BEGIN_DATA_FORMAT") { section = Section::kFormat; continue; }
    if (first == "END_DATA_FORMAT") { section = Section::kHeader; continue; }
    if (first == "BEGIN_DATA") { section = Section::kData; continue; }
    if (first == "END_DATA") { section = Section::kHeader; saw_data_end = true; continue; }
    switch (section) {
      case Section::kHeader:
        if (first == "NUMBER_OF_SETS") {
          std::string v;
          is >> v;
          declared_sets = static_cast<long>(ParseNumber(v, path, line_no));
        }
        break;
      case Section::kFormat: {
        std::string field = first;
        do {
          if (field.rfind("SPEC_", 0) != 0)
            throw InputError(path + ":" + std::to_string(line_no) + ": expected SPEC_<nm> fields, found '" +
                             field + "'");
          out.wavelength_nm.push_back(ParseNumber(field.substr(5), path, line_no));
        } while (is >> field);
        break;
      }
      case Section::kData: {
        std::vector<double> row;
        std::string token = first;
        do row.push_back(ParseNumber(token, path, line_no));
        while (is >> token);
        if (row.size() != out.wavelength_nm.size())
          throw InputError(path + ":" + std::to_string(line_no) + ": data row has " +
                           std::to_string(row.size()) + " values, expected " +
                           std::to_string(out.wavelength_nm.size()) + " (one per SPEC_ field)");
        out.sets.push_back(std::move(row));
        break;
      }
    }
  }
  if (out.wavelength_nm.empty() || out.sets.empty() || !saw_data_end)
    throw InputError(path + ": not a CGATS spectral file (no BEGIN_DATA_FORMAT/BEGIN_DATA ... END_DATA blocks)");
  if (declared_sets >= 0 && static_cast<std::size_t>(declared_sets) != out.sets.size())
    throw InputError(path + ": NUMBER_OF_SETS is " + std::to_string(declared_sets) + " but " +
                     std::to_string(out.sets.size()) + " data rows were found");
  return out;
}

}  // namespace filmcolor
