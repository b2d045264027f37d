// Material files (see material_file.h).
//
// CSV partial-column rule (LoadNkCsv):
//   * every row must have a wavelength; the wavelengths must be strictly
//     ascending over all rows, also rows whose n or k is empty;
//   * if the k field is empty in EVERY row, the file is "n only" data and
//     k = 0 wherever n is given;
//   * otherwise a row is usable only when both n and k are given;
//   * the usable rows must form one contiguous block: empty rows before the
//     first and after the last usable row only shrink the range (as in the
//     shared reference CSVs, which leave rows outside the source range empty),
//     but an incomplete row between two usable rows is an InputError — data
//     are never interpolated across a hole, and valid rows are never dropped
//     silently;
//   * a file without any usable row is an InputError.
#include "common/io/material_file.h"
#include "common/io/whole_file.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>
#include <sstream>
#include <utility>

#include <yaml-cpp/yaml.h>

#include "common/colour/wavelength_grid.h"
#include "common/core/errors.h"
#include "common/core/input_file.h"
#include "common/core/text.h"

namespace filmcolor {
namespace {

// Same tolerance as TabulatedFunction's range test.
constexpr double kRangeTolNm = 1e-9;
constexpr double kNmPerUm = 1000.0;

// The whole file; its size is checked against `limits` first (what parsing
// it holds is proportional to it and not counted).
std::string ReadFileBytes(const std::string& path, const ReadLimits& limits) {
  if (const std::string problem = InputFileProblem(path); !problem.empty())
    throw InputError(path + ": the path " + problem);
  return ReadWholeFile(path, "the material file", limits);
}

// ---------------------------------------------------------------------------
// File materials (YAML and CSV): an n part and an optional k part.
// ---------------------------------------------------------------------------
struct IndexPart {
  std::string what;                        // e.g. "tabulated nk", "formula 1"
  std::function<double(double)> value;     // λ [nm] → n or k; may throw InputError
  double min_nm = 0, max_nm = 0;
};

class FileMaterial final : public Material {
 public:
  FileMaterial(std::string path, std::string hash, IndexPart n, std::optional<IndexPart> k)
      : path_(std::move(path)), hash_(std::move(hash)), n_(std::move(n)), k_(std::move(k)) {
    min_nm_ = n_.min_nm;
    max_nm_ = n_.max_nm;
    if (k_) {
      min_nm_ = std::max(min_nm_, k_->min_nm);
      max_nm_ = std::min(max_nm_, k_->max_nm);
      if (!(min_nm_ <= max_nm_))
        throw InputError(path_ + ": the n data (" + n_.what + ", " + FormatRangeNm(n_.min_nm, n_.max_nm) +
                         ") and the k data (" + k_->what + ", " + FormatRangeNm(k_->min_nm, k_->max_nm) +
                         ") do not overlap");
    }
  }

  ComplexIndex Index(double lambda_nm) const override {
    if (!(lambda_nm >= min_nm_ - kRangeTolNm && lambda_nm <= max_nm_ + kRangeTolNm))
      throw InputError(path_ + ": wavelength " + FormatNumber(lambda_nm) + " nm is outside the range " +
                       FormatRangeNm(min_nm_, max_nm_) + " of this material (" + RangeDetail() + ")");
    const double n = n_.value(lambda_nm);
    const double k = k_ ? k_->value(lambda_nm) : 0.0;
    return {n, k};
  }
  std::string Id() const override { return "file:" + path_; }
  std::string SourceHash() const override { return hash_; }
  double MinWavelengthNm() const override { return min_nm_; }
  double MaxWavelengthNm() const override { return max_nm_; }

 private:
  std::string RangeDetail() const {
    if (k_ && k_->what == n_.what && k_->min_nm == n_.min_nm && k_->max_nm == n_.max_nm)
      return "n and k: " + n_.what;
    std::string s = "n: " + n_.what + ", " + FormatRangeNm(n_.min_nm, n_.max_nm) + "; k: ";
    if (k_) return s + k_->what + ", " + FormatRangeNm(k_->min_nm, k_->max_nm);
    return s + "not given, taken as 0";
  }

  std::string path_, hash_;
  IndexPart n_;
  std::optional<IndexPart> k_;
  double min_nm_ = 0, max_nm_ = 0;
};

IndexPart TabulatedPart(std::string what, std::vector<double> lambda_nm, std::vector<double> values,
                        const std::string& source) {
  auto table = std::make_shared<TabulatedFunction>(std::move(lambda_nm), std::move(values), source);
  IndexPart part;
  part.what = std::move(what);
  part.min_nm = table->min_x();
  part.max_nm = table->max_x();
  part.value = [table](double x) { return (*table)(x); };
  return part;
}

// ---------------------------------------------------------------------------
// refractiveindex.info dispersion formulas 1–5, λ in µm, C[1..] 1-based
// (M. N. Polyanskiy, "Refractiveindex.info database of optical constants",
// Sci. Data 11, 94 (2024), and the database's "Dispersion formulas" document):
//   1 Sellmeier:        n² − 1 = C1 + Σ_{i=2,4,..} C_i λ² / (λ² − C_{i+1}²)
//   2 Sellmeier-2:      n² − 1 = C1 + Σ_{i=2,4,..} C_i λ² / (λ² − C_{i+1})
//   3 Polynomial:       n²     = C1 + Σ_{i=2,4,..} C_i λ^C_{i+1}
//   4 RefractiveIndex.INFO:
//                       n²     = C1 + C2 λ^C3 / (λ² − C4^C5) + C6 λ^C7 / (λ² − C8^C9)
//                                   + Σ_{i=10,12,..} C_i λ^C_{i+1}
//   5 Cauchy:           n      = C1 + Σ_{i=2,4,..} C_i λ^C_{i+1}
// Missing trailing coefficients are 0; terms with C_i = 0 are skipped (so that
// 0·λ^x or 0/0 never arises).  Formulas give n only.
// ---------------------------------------------------------------------------
std::size_t MaxFormulaCoefficients(int formula) { return formula == 5 ? 11 : 17; }

// Returns n, or NaN if n² < 0 or the formula hits a pole.
double EvaluateRefractiveIndexInfoFormula(int formula, const std::vector<double>& coefficients,
                                          double lambda_um) {
  std::array<double, 18> C{};  // C[1..17]
  for (std::size_t i = 0; i < coefficients.size(); ++i) C[i + 1] = coefficients[i];
  const double l = lambda_um;
  const double l2 = l * l;
  double sum = 0;
  switch (formula) {
    case 1:
      sum = 1 + C[1];
      for (int i = 2; i <= 16; i += 2)
        if (C[i] != 0) sum += C[i] * l2 / (l2 - C[i + 1] * C[i + 1]);
      break;
    case 2:
      sum = 1 + C[1];
      for (int i = 2; i <= 16; i += 2)
        if (C[i] != 0) sum += C[i] * l2 / (l2 - C[i + 1]);
      break;
    case 3:
      sum = C[1];
      for (int i = 2; i <= 16; i += 2)
        if (C[i] != 0) sum += C[i] * std::pow(l, C[i + 1]);
      break;
    case 4:
      sum = C[1];
      if (C[2] != 0) sum += C[2] * std::pow(l, C[3]) / (l2 - std::pow(C[4], C[5]));
      if (C[6] != 0) sum += C[6] * std::pow(l, C[7]) / (l2 - std::pow(C[8], C[9]));
      for (int i = 10; i <= 16; i += 2)
        if (C[i] != 0) sum += C[i] * std::pow(l, C[i + 1]);
      break;
    case 5: {
      double n = C[1];
      for (int i = 2; i <= 10; i += 2)
        if (C[i] != 0) n += C[i] * std::pow(l, C[i + 1]);
      return n;
    }
    default:
      FILMCOLOR_CHECK(formula >= 1 && formula <= 5);
  }
  if (!(sum >= 0)) return std::nan("");
  return std::sqrt(sum);
}

IndexPart FormulaPart(const std::string& path, const std::string& entry_name, int formula,
                      std::vector<double> coefficients, double min_um, double max_um) {
  IndexPart part;
  part.what = "formula " + std::to_string(formula);
  part.min_nm = min_um * kNmPerUm;
  part.max_nm = max_um * kNmPerUm;
  part.value = [path, entry_name, formula, coefficients = std::move(coefficients)](double lambda_nm) {
    const double lambda_um = lambda_nm / kNmPerUm;
    const double n = EvaluateRefractiveIndexInfoFormula(formula, coefficients, lambda_um);
    if (!std::isfinite(n))
      throw InputError(path + ": " + entry_name + " (formula " + std::to_string(formula) +
                       ") gives no real n at " + FormatNumber(lambda_nm) +
                       " nm (negative n² or a pole of the formula)");
    return n;
  };
  return part;
}

// Numbers from a YAML scalar "a b c" (or a YAML sequence of numbers).
std::vector<double> YamlNumbers(const YAML::Node& node, const std::string& path, const std::string& where) {
  std::vector<std::string> tokens;
  if (node.IsScalar()) {
    tokens = SplitWhitespace(node.Scalar());
  } else if (node.IsSequence()) {
    for (const YAML::Node& item : node) {
      if (!item.IsScalar()) throw InputError(path + ": " + where + ": expected numbers, found a nested structure");
      tokens.push_back(Trim(item.Scalar()));
    }
  } else {
    throw InputError(path + ": " + where + ": expected a list of numbers");
  }
  std::vector<double> numbers;
  for (const std::string& t : tokens) {
    double v = 0;
    switch (ParseNumber(t, &v)) {
      case NumberParse::kOk: numbers.push_back(v); break;
      case NumberParse::kNotFinite:
        throw InputError(path + ": " + where + ": non-finite value '" + t + "' (NaN, infinity or out of range)");
      case NumberParse::kNotANumber:
        throw InputError(path + ": " + where + ": '" + t + "' is not a number");
    }
  }
  return numbers;
}

std::string NormalizeSpaces(const std::string& s) {
  std::string out;
  for (const std::string& w : SplitWhitespace(s)) out += (out.empty() ? "" : " ") + w;
  return out;
}

// Rows "λ v1 [v2]" of a `tabulated ...` entry: λ in µm → nm, strictly ascending.
void ParseYamlTable(const std::string& data, std::size_t columns, const std::string& path,
                    const std::string& entry_name, std::vector<double>* lambda_nm,
                    std::vector<std::vector<double>>* values) {
  values->assign(columns - 1, {});
  std::size_t row = 0;
  for (const std::string& line : SplitLines(data)) {
    const std::vector<std::string> tokens = SplitWhitespace(line);
    if (tokens.empty()) continue;
    ++row;
    const std::string where = entry_name + ", data row " + std::to_string(row);
    if (tokens.size() != columns)
      throw InputError(path + ": " + where + ": expected " + std::to_string(columns) + " numbers (" +
                       (columns == 3 ? "wavelength_um n k" : "wavelength_um value") + "), got " +
                       std::to_string(tokens.size()) + " in '" + Trim(line) + "'");
    std::vector<double> v(columns);
    for (std::size_t c = 0; c < columns; ++c) {
      switch (ParseNumber(tokens[c], &v[c])) {
        case NumberParse::kOk: break;
        case NumberParse::kNotFinite:
          throw InputError(path + ": " + where + ": non-finite value '" + tokens[c] + "' (NaN, infinity or out of range)");
        case NumberParse::kNotANumber:
          throw InputError(path + ": " + where + ": '" + tokens[c] + "' is not a number");
      }
    }
    if (!(v[0] > 0))
      throw InputError(path + ": " + where + ": wavelength " + tokens[0] + " um must be > 0");
    const double x_nm = v[0] * kNmPerUm;
    if (!lambda_nm->empty() && !(x_nm > lambda_nm->back()))
      throw InputError(path + ": " + where + ": wavelength " + tokens[0] +
                       " um does not exceed the previous row's " + FormatNumber(lambda_nm->back() / kNmPerUm) +
                       " um (wavelengths must be strictly ascending)");
    lambda_nm->push_back(x_nm);
    for (std::size_t c = 1; c < columns; ++c) (*values)[c - 1].push_back(v[c]);
  }
  if (row == 0) throw InputError(path + ": " + entry_name + ": the data block has no rows");
}

std::shared_ptr<const Material> ParseRefractiveIndexInfoYaml(const std::string& path, const std::string& bytes) {
  YAML::Node root;
  try {
    root = YAML::Load(bytes);
  } catch (const YAML::Exception& e) {
    throw InputError(path + ": not valid YAML: " + e.msg + " (line " + std::to_string(e.mark.line + 1) +
                     ", column " + std::to_string(e.mark.column + 1) + ")");
  }
  if (!root.IsMap())
    throw InputError(path + ": not a refractiveindex.info data file (expected a YAML mapping with a DATA list)");
  const YAML::Node data = root["DATA"];
  if (!data) throw InputError(path + ": no DATA key (expected a refractiveindex.info data file)");
  if (!data.IsSequence() || data.size() == 0)
    throw InputError(path + ": DATA must be a non-empty list of entries with a 'type'");

  std::optional<IndexPart> n_part, k_part;
  const auto set_part = [&](std::optional<IndexPart>* slot, IndexPart part, const char* quantity,
                            const std::string& entry_name) {
    if (*slot)
      throw InputError(path + ": " + entry_name + " (" + part.what + ") gives " + quantity +
                       " a second time (already from " + (*slot)->what + ")");
    *slot = std::move(part);
  };

  for (std::size_t e = 0; e < data.size(); ++e) {
    const YAML::Node entry = data[e];
    const std::string entry_name = "DATA entry " + std::to_string(e + 1);
    if (!entry.IsMap() || !entry["type"] || !entry["type"].IsScalar())
      throw InputError(path + ": " + entry_name + ": expected a mapping with a 'type' key");
    const std::string type = NormalizeSpaces(entry["type"].Scalar());

    if (type == "tabulated nk" || type == "tabulated n" || type == "tabulated k") {
      const YAML::Node table = entry["data"];
      if (!table || !table.IsScalar())
        throw InputError(path + ": " + entry_name + " (" + type + "): missing 'data' block");
      const std::size_t columns = type == "tabulated nk" ? 3 : 2;
      std::vector<double> lambda_nm;
      std::vector<std::vector<double>> values;
      ParseYamlTable(table.Scalar(), columns, path, entry_name + " (" + type + ")", &lambda_nm, &values);
      if (type == "tabulated nk") {
        set_part(&n_part, TabulatedPart(type, lambda_nm, values[0], path + " (n)"), "n", entry_name);
        set_part(&k_part, TabulatedPart(type, lambda_nm, values[1], path + " (k)"), "k", entry_name);
      } else if (type == "tabulated n") {
        set_part(&n_part, TabulatedPart(type, lambda_nm, values[0], path + " (n)"), "n", entry_name);
      } else {
        set_part(&k_part, TabulatedPart(type, lambda_nm, values[0], path + " (k)"), "k", entry_name);
      }
      continue;
    }

    int formula = 0;
    if (type.size() == 9 && type.compare(0, 8, "formula ") == 0 && type[8] >= '1' && type[8] <= '5')
      formula = type[8] - '0';
    if (formula == 0)
      throw InputError(path + ": " + entry_name + ": unsupported type '" + type +
                       "' (supported: tabulated nk, tabulated n, tabulated k, formula 1 to formula 5)");
    const std::string where = entry_name + " (" + type + ")";
    if (!entry["coefficients"]) throw InputError(path + ": " + where + ": missing 'coefficients'");
    if (!entry["wavelength_range"]) throw InputError(path + ": " + where + ": missing 'wavelength_range'");
    std::vector<double> coefficients = YamlNumbers(entry["coefficients"], path, where + " coefficients");
    const std::vector<double> range_um = YamlNumbers(entry["wavelength_range"], path, where + " wavelength_range");
    if (coefficients.empty() || coefficients.size() > MaxFormulaCoefficients(formula))
      throw InputError(path + ": " + where + ": expected 1 to " +
                       std::to_string(MaxFormulaCoefficients(formula)) + " coefficients, got " +
                       std::to_string(coefficients.size()));
    if (range_um.size() != 2 || !(range_um[0] > 0) || !(range_um[1] > range_um[0]))
      throw InputError(path + ": " + where + ": wavelength_range must be two numbers 0 < min < max (um)");
    set_part(&n_part, FormulaPart(path, entry_name, formula, std::move(coefficients), range_um[0], range_um[1]),
             "n", entry_name);
  }
  if (!n_part) throw InputError(path + ": DATA gives no n (only a tabulated k entry)");
  return std::make_shared<FileMaterial>(path, Fnv1a64Hex(bytes), std::move(*n_part), std::move(k_part));
}

// Splits a CSV line on ',' keeping empty fields ("360,," → {"360", "", ""}).
std::vector<std::string> SplitCsvFields(const std::string& line) {
  std::vector<std::string> fields;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    fields.push_back(Trim(line.substr(start, comma == std::string::npos ? std::string::npos : comma - start)));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return fields;
}

struct CsvRow {
  std::size_t line = 0;
  double lambda_nm = 0;
  std::optional<double> n, k;
};

std::shared_ptr<const Material> ParseNkCsv(const std::string& path, const std::string& bytes) {
  std::vector<std::string> lines = SplitLines(bytes);
  if (!lines.empty() && lines[0].compare(0, 3, "\xEF\xBB\xBF") == 0) lines[0].erase(0, 3);  // UTF-8 BOM

  std::size_t i = 0;
  while (i < lines.size() && Trim(lines[i]).empty()) ++i;
  if (i == lines.size()) throw InputError(path + ": empty file (expected the header 'wavelength_nm,n,k')");
  const std::vector<std::string> header = SplitCsvFields(lines[i]);
  if (header != std::vector<std::string>{"wavelength_nm", "n", "k"})
    throw InputError(path + ": line " + std::to_string(i + 1) + ": expected the header 'wavelength_nm,n,k', got '" +
                     Trim(lines[i]) + "'");

  std::vector<CsvRow> rows;
  for (++i; i < lines.size(); ++i) {
    if (Trim(lines[i]).empty()) continue;
    const std::string where = path + ": line " + std::to_string(i + 1);
    const std::vector<std::string> fields = SplitCsvFields(lines[i]);
    if (fields.size() != 3)
      throw InputError(where + ": expected 3 comma-separated fields (wavelength_nm,n,k), got " +
                       std::to_string(fields.size()));
    CsvRow row;
    row.line = i + 1;
    const char* names[3] = {"wavelength_nm", "n", "k"};
    std::array<std::optional<double>, 3> v;
    for (std::size_t c = 0; c < 3; ++c) {
      if (fields[c].empty()) continue;
      double x = 0;
      switch (ParseNumber(fields[c], &x)) {
        case NumberParse::kOk: v[c] = x; break;
        case NumberParse::kNotFinite:
          throw InputError(where + ": " + names[c] + " is '" + fields[c] + "' (NaN, infinity or out-of-range values are not allowed)");
        case NumberParse::kNotANumber:
          throw InputError(where + ": " + names[c] + " '" + fields[c] + "' is not a number");
      }
    }
    if (!v[0]) throw InputError(where + ": the wavelength_nm field is empty");
    if (!(*v[0] > 0)) throw InputError(where + ": wavelength " + fields[0] + " nm must be > 0");
    if (!rows.empty() && !(*v[0] > rows.back().lambda_nm))
      throw InputError(where + ": wavelength " + fields[0] + " nm does not exceed the previous row's " +
                       FormatNumber(rows.back().lambda_nm) + " nm (wavelengths must be strictly ascending)");
    row.lambda_nm = *v[0];
    row.n = v[1];
    row.k = v[2];
    rows.push_back(row);
  }
  if (rows.empty()) throw InputError(path + ": no data rows after the header");

  // Partial-column rule: see the comment at the top of this file.
  const bool n_only = std::none_of(rows.begin(), rows.end(), [](const CsvRow& r) { return r.k.has_value(); });
  const auto usable = [n_only](const CsvRow& r) { return r.n.has_value() && (n_only || r.k.has_value()); };
  const auto first = std::find_if(rows.begin(), rows.end(), usable);
  if (first == rows.end())
    throw InputError(path + (n_only ? ": no row has an n value" : ": no row has both n and k"));
  const auto last_rev = std::find_if(rows.rbegin(), rows.rend(), usable);
  const auto last = std::prev(last_rev.base());
  const auto hole = std::find_if_not(first, last, usable);
  if (hole != last)
    throw InputError(path + ": line " + std::to_string(hole->line) + " (" + FormatNumber(hole->lambda_nm) +
                     " nm) lacks " + (hole->n ? "k" : "n") + " between complete rows at lines " +
                     std::to_string(first->line) + " and " + std::to_string(last->line) +
                     " (complete rows must form one contiguous block)");

  std::vector<double> lambda_nm, n, k;
  for (auto it = first; it != std::next(last); ++it) {
    lambda_nm.push_back(it->lambda_nm);
    n.push_back(*it->n);
    if (!n_only) k.push_back(*it->k);
  }
  IndexPart n_part = TabulatedPart("CSV n", lambda_nm, std::move(n), path + " (n)");
  std::optional<IndexPart> k_part;
  if (!n_only) k_part = TabulatedPart("CSV k", std::move(lambda_nm), std::move(k), path + " (k)");
  return std::make_shared<FileMaterial>(path, Fnv1a64Hex(bytes), std::move(n_part), std::move(k_part));
}

std::string LowercaseExtension(const std::string& spec) {
  std::string ext = std::filesystem::path(spec).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

}  // namespace

std::shared_ptr<const Material> MaterialFromSpec(const std::string& spec, const std::string& what,
                                                 const ReadLimits& limits) {
  if (auto builtin = BuiltinMaterial(spec)) return builtin;

  const std::string ext = LowercaseExtension(spec);
  const bool yaml = ext == ".yml" || ext == ".yaml";
  if (!yaml && ext != ".csv") {
    std::string names;
    for (const std::string& n : BuiltinMaterialNames()) names += std::string(names.empty() ? "" : ", ") + n;
    throw InputError(what + ": unknown material '" + spec + "' (expected one of: " + names +
                     " or a .yml/.yaml/.csv path)");
  }
  if (const std::string problem = InputFileProblem(spec); !problem.empty())
    throw InputError(what + ": material file '" + spec + "' " + problem);
  try {
    return yaml ? LoadRefractiveIndexInfoYaml(spec, limits) : LoadNkCsv(spec, limits);
  } catch (const InputError& e) {
    throw InputError(what + ": " + e.what());
  }
}

std::shared_ptr<const Material> LoadRefractiveIndexInfoYaml(const std::string& path, const ReadLimits& limits) {
  const std::string bytes = ReadFileBytes(path, limits);
  try {
    return ParseRefractiveIndexInfoYaml(path, bytes);
  } catch (const YAML::Exception& e) {  // e.g. a conversion error deep in the tree
    throw InputError(path + ": malformed refractiveindex.info file: " + e.msg);
  }
}

std::shared_ptr<const Material> LoadNkCsv(const std::string& path, const ReadLimits& limits) {
  return ParseNkCsv(path, ReadFileBytes(path, limits));
}

}  // namespace filmcolor
