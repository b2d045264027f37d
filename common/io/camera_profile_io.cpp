#include "common/io/camera_profile_io.h"

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "common/core/atomic_file.h"
#include "common/core/errors.h"
#include "common/core/input_file.h"
#include "common/core/text.h"
#include "common/io/json_input.h"
#include "common/io/whole_file.h"

namespace filmcolor {
namespace {

using Json = nlohmann::json;

constexpr const char* kRootTerms[3] = {"sqrt(r*g)", "sqrt(g*b)", "sqrt(r*b)"};

// One-line refusals naming the file and the entry.
class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}
  [[noreturn]] void Fail(const std::string& entry, const std::string& detail) const {
    throw InputError(source_ + ": camera profile: " + (entry.empty() ? "" : "'" + entry + "' ") + detail);
  }
  const Json& Member(const Json& object, const std::string& key, const std::string& entry) const {
    const auto it = object.find(key);
    if (it == object.end()) Fail(entry, "is missing");
    return *it;
  }
  double Number(const Json& v, const std::string& entry) const {
    if (!v.is_number()) Fail(entry, "is " + Describe(v) + "; expected a number");
    const double x = v.get<double>();
    if (!std::isfinite(x)) Fail(entry, "is not finite; expected a finite number");
    return x;
  }
  std::vector<double> Numbers(const Json& v, const std::string& entry, std::size_t size = 0) const {
    if (!v.is_array()) Fail(entry, "is " + Describe(v) + "; expected an array of numbers");
    if (size && v.size() != size)
      Fail(entry, "has " + std::to_string(v.size()) + " entries; expected " + std::to_string(size));
    std::vector<double> out;
    for (std::size_t i = 0; i < v.size(); ++i) out.push_back(Number(v[i], entry + "[" + std::to_string(i) + "]"));
    return out;
  }
  Mat3 Matrix(const Json& v, const std::string& entry) const {
    if (!v.is_array() || v.size() != 3) Fail(entry, "expected 3 rows of 3 numbers");
    Mat3 m{};
    for (std::size_t r = 0; r < 3; ++r) {
      const std::vector<double> row = Numbers(v[r], entry + "[" + std::to_string(r) + "]", 3);
      for (std::size_t c = 0; c < 3; ++c) m[r][c] = row[c];
    }
    return m;
  }
  std::string String(const Json& v, const std::string& entry) const {
    if (!v.is_string()) Fail(entry, "is " + Describe(v) + "; expected a string");
    return v.get<std::string>();
  }
  void OnlyKeys(const Json& object, const std::set<std::string>& keys, const std::string& entry) const {
    for (const auto& item : object.items())
      if (!keys.count(item.key())) {
        std::string list;
        for (const std::string& k : keys) list += (list.empty() ? "" : ", ") + k;
        Fail(entry.empty() ? item.key() : entry + "." + item.key(), "is not a key of the format; expected one of: " + list);
      }
  }
  static std::string Describe(const Json& v) {
    if (v.is_null()) return "null";
    if (v.is_string()) return "the string \"" + v.get<std::string>() + "\"";
    if (v.is_boolean()) return "a boolean";
    if (v.is_array()) return "an array";
    if (v.is_object()) return "an object";
    return "a number";
  }

 private:
  std::string source_;
};

Json MatrixJson(const Mat3& m) {
  Json rows = Json::array();
  for (const auto& row : m) rows.push_back({row[0], row[1], row[2]});
  return rows;
}

// A profile is a few kilobytes; a LUT of 65536 entries per channel in full
// precision is about 5 MB.
constexpr std::uint64_t kMaxCameraProfileBytes = std::uint64_t{16} << 20;

std::string ReadText(const std::string& path) {
  if (const std::string problem = InputFileProblem(path); !problem.empty())
    throw InputError(path + ": camera profile " + problem);
  return ReadWholeFile(path, "the camera profile", kMaxCameraProfileBytes, "the size limit of a camera profile");
}

}  // namespace

CameraProfile ParseCameraProfileJson(const std::string& text, const std::string& source) {
  const Reader r(source);
  const Json j = ParseJsonDocument(text, source + ": camera profile: ");
  if (!j.is_object()) r.Fail("", "expected a JSON object with \"format\": \"" + std::string(kCameraProfileFormat) + "\"");
  r.OnlyKeys(j, {"format", "version", "illuminant", "linearisation", "gains", "matrix", "root_polynomial", "provenance"},
             "");
  const std::string format = r.String(r.Member(j, "format", "format"), "format");
  if (format != kCameraProfileFormat)
    r.Fail("format", "is \"" + format + "\"; expected \"" + kCameraProfileFormat + "\"");
  const Json& version = r.Member(j, "version", "version");
  if (!version.is_number_integer())
    r.Fail("version", "is " + Reader::Describe(version) + "; expected the integer " +
                          std::to_string(kCameraProfileVersion));
  if (version.get<long long>() != kCameraProfileVersion)
    r.Fail("version", "is " + std::to_string(version.get<long long>()) + "; this program reads version " +
                          std::to_string(kCameraProfileVersion) + " (a newer filmcolor wrote it, or it is not a profile)");

  CameraProfile p;
  p.illuminant = r.String(r.Member(j, "illuminant", "illuminant"), "illuminant");

  const Json& lin = r.Member(j, "linearisation", "linearisation");
  if (!lin.is_object()) r.Fail("linearisation", "expected an object with a \"curve\"");
  const std::string curve = r.String(r.Member(lin, "curve", "linearisation.curve"), "linearisation.curve");
  if (curve == "srgb") {
    r.OnlyKeys(lin, {"curve"}, "linearisation");
    p.curve = ToneCurve::kSrgb;
  } else if (curve == "gamma") {
    r.OnlyKeys(lin, {"curve", "exponent"}, "linearisation");
    p.curve = ToneCurve::kGamma;
    p.gamma = r.Number(r.Member(lin, "exponent", "linearisation.exponent"), "linearisation.exponent");
  } else if (curve == "lut") {
    r.OnlyKeys(lin, {"curve", "lut"}, "linearisation");
    p.curve = ToneCurve::kLut;
    const Json& lut = r.Member(lin, "lut", "linearisation.lut");
    if (!lut.is_object()) r.Fail("linearisation.lut", "expected an object with arrays \"r\", \"g\", \"b\"");
    r.OnlyKeys(lut, {"r", "g", "b"}, "linearisation.lut");
    const char* names[3] = {"r", "g", "b"};
    for (std::size_t c = 0; c < 3; ++c) {
      const std::string entry = std::string("linearisation.lut.") + names[c];
      p.lut[c] = r.Numbers(r.Member(lut, names[c], entry), entry);
    }
  } else {
    r.Fail("linearisation.curve", "is \"" + curve + "\"; expected \"srgb\", \"gamma\" or \"lut\"");
  }

  if (j.contains("gains")) {
    const std::vector<double> g = r.Numbers(j["gains"], "gains", 3);
    p.gains = {g[0], g[1], g[2]};
  }
  p.matrix = r.Matrix(r.Member(j, "matrix", "matrix"), "matrix");
  if (j.contains("root_polynomial")) {
    const Json& rp = j["root_polynomial"];
    if (!rp.is_object()) r.Fail("root_polynomial", "expected an object with \"degree\": 2 and a \"matrix\"");
    r.OnlyKeys(rp, {"degree", "terms", "matrix"}, "root_polynomial");
    const Json& degree = r.Member(rp, "degree", "root_polynomial.degree");
    if (!degree.is_number_integer() || degree.get<long long>() != 2)
      r.Fail("root_polynomial.degree", "is " + degree.dump() + "; expected 2 (the only degree implemented)");
    if (rp.contains("terms")) {
      const Json& terms = rp["terms"];
      bool ok = terms.is_array() && terms.size() == 3;
      for (std::size_t k = 0; ok && k < 3; ++k) ok = terms[k].is_string() && terms[k].get<std::string>() == kRootTerms[k];
      if (!ok) r.Fail("root_polynomial.terms", "expected [\"sqrt(r*g)\", \"sqrt(g*b)\", \"sqrt(r*b)\"] (the columns of its matrix)");
    }
    p.root_polynomial = r.Matrix(r.Member(rp, "matrix", "root_polynomial.matrix"), "root_polynomial.matrix");
  }
  if (j.contains("provenance")) {
    if (!j["provenance"].is_object()) r.Fail("provenance", "is " + Reader::Describe(j["provenance"]) + "; expected an object");
    p.provenance_json = j["provenance"].dump();
  }
  try {
    ValidateCameraProfile(p);
  } catch (const QuantityError& e) {
    r.Fail("", e.detail());
  }
  p.source_id = "file:" + source;
  p.source_text = text;
  p.source_hash = Fnv1a64Hex(text);
  return p;
}

CameraProfile ReadCameraProfileFile(const std::string& path) { return ParseCameraProfileJson(ReadText(path), path); }

std::string CameraProfileToJsonText(const CameraProfile& p) {
  Json j = Json::object();
  j["format"] = kCameraProfileFormat;
  j["version"] = kCameraProfileVersion;
  j["illuminant"] = p.illuminant;
  Json lin = {{"curve", ToneCurveName(p.curve)}};
  if (p.curve == ToneCurve::kGamma) lin["exponent"] = p.gamma;
  if (p.curve == ToneCurve::kLut) lin["lut"] = {{"r", p.lut[0]}, {"g", p.lut[1]}, {"b", p.lut[2]}};
  j["linearisation"] = lin;
  j["gains"] = {p.gains[0], p.gains[1], p.gains[2]};
  j["matrix"] = MatrixJson(p.matrix);
  if (p.root_polynomial)
    j["root_polynomial"] = {{"degree", 2},
                            {"terms", {kRootTerms[0], kRootTerms[1], kRootTerms[2]}},
                            {"matrix", MatrixJson(*p.root_polynomial)}};
  if (!p.provenance_json.empty()) j["provenance"] = Json::parse(p.provenance_json);
  return j.dump(2) + "\n";
}

void WriteCameraProfileFile(const CameraProfile& p, const std::string& path, const std::string& option) {
  const std::string text = CameraProfileToJsonText(p);
  AtomicOutput out(path, option);
  WriteFileBytes(out.temp_path(), text.data(), text.size(), option + " " + path);
  out.Commit();
}

CameraProfileRecord RecordOf(const CameraProfile& p) {
  CameraProfileRecord r;
  r.id = p.source_id;
  r.text = p.source_text.empty() ? CameraProfileToJsonText(p) : p.source_text;
  r.hash = p.source_text.empty() ? Fnv1a64Hex(r.text) : p.source_hash;
  return r;
}

}  // namespace filmcolor
