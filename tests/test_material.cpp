// Tests for common/material: built-in dispersion formulas checked against the
// refractiveindex.info tables of the same models, the YAML and CSV loaders
// checked against the CSV companions in tests/data/optics (made by
// to_csv.py, an independent parser), and the error messages of bad input.
#include "common/core/text.h"
#include "common/io/material_file.h"
#include "common/io/read_limits.h"
#include "common/optics/material.h"

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "common/core/errors.h"
#include "tests/test_paths.h"

namespace filmcolor {
namespace {

namespace fs = std::filesystem;

// Tolerances, one per comparison kind.
// Built-in model vs the refractiveindex.info table of the same model, linearly
// interpolated, values printed with 5 significant digits.  The LD table is
// dense (1000 nodes, ~2 nm apart at 500 nm): 1e-3 in n and k.
constexpr double kModelVsDenseTableAbs = 1e-3;
// LOOSER: the BB table is coarse (200 nodes linear in energy, ~9 nm apart at
// 400 nm), so linear interpolation between its nodes alone departs from the
// model by up to 1.2e-3 in the visible; the model itself is checked at the
// nodes to 1e-4 (kModelVsTableNodeRel).
constexpr double kModelVsCoarseTableAbs = 2e-3;
// Built-in model vs the table at the table's own nodes: only the 5-digit
// rounding of the table remains (≤ 5e-5 relative, 2x margin).
constexpr double kModelVsTableNodeRel = 1e-4;
// Loaded file vs its CSV companion: the CSV holds 7 significant digits.
constexpr double kCsvRel = 1e-5;
// Two evaluations of the same closed formula (built-in vs YAML formula).
constexpr double kSameFormulaAbs = 1e-9;

std::string OpticsDir() { return filmcolor_test::DataDir() + "/optics"; }

bool CloseRel(double a, double b, double rel) {
  return std::abs(a - b) <= rel * std::max(std::abs(a), std::abs(b)) + 1e-300;
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

// Runs `fn`, expects an InputError whose message contains every needle, and
// returns the message.
std::string ExpectInputError(const std::function<void()>& fn, const std::vector<std::string>& needles) {
  try {
    fn();
  } catch (const InputError& e) {
    const std::string msg = e.what();
    for (const std::string& needle : needles)
      EXPECT_NE(msg.find(needle), std::string::npos) << "message '" << msg << "' lacks '" << needle << "'";
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "message is not one line: " << msg;
    return msg;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected InputError, got another exception: " << e.what();
    return "";
  }
  ADD_FAILURE() << "expected InputError, nothing was thrown";
  return "";
}

// One row of a shared CSV companion, parsed independently of LoadNkCsv.
struct ReferenceRow {
  double lambda_nm;
  std::optional<double> n, k;
};

std::vector<ReferenceRow> ReadReferenceCsv(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);  // header
  EXPECT_EQ(line, "wavelength_nm,n,k") << path;
  std::vector<ReferenceRow> rows;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string field;
    while (std::getline(ss, field, ',')) f.push_back(field);
    while (f.size() < 3) f.emplace_back();
    ReferenceRow r{std::stod(f[0]), std::nullopt, std::nullopt};
    if (!f[1].empty()) r.n = std::stod(f[1]);
    if (!f[2].empty()) r.k = std::stod(f[2]);
    rows.push_back(r);
  }
  return rows;
}

std::vector<std::string> SharedYamlFiles() {
  std::vector<std::string> files;
  for (const auto& entry : fs::directory_iterator(OpticsDir()))
    if (entry.path().extension() == ".yml") files.push_back(entry.path().string());
  std::sort(files.begin(), files.end());
  return files;
}

std::string CsvCompanion(const std::string& yml) { return fs::path(yml).replace_extension(".csv").string(); }

// Wavelength (nm), n, k of every node of a single `tabulated nk` file.
struct TableNode { double lambda_nm, n, k; };
std::vector<TableNode> ReadTabulatedNkNodes(const std::string& path) {
  const YAML::Node root = YAML::LoadFile(path);
  std::istringstream data(root["DATA"][0]["data"].as<std::string>());
  std::vector<TableNode> nodes;
  double lambda_um, n, k;
  while (data >> lambda_um >> n >> k) nodes.push_back({lambda_um * 1000.0, n, k});
  return nodes;
}

// A fresh temporary directory per test.
class MaterialFilesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string templ = (fs::temp_directory_path() / "filmcolor_material_XXXXXX").string();
    ASSERT_NE(mkdtemp(templ.data()), nullptr);
    dir_ = templ;
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  std::string Write(const std::string& name, const std::string& text) {
    const std::string path = (dir_ / name).string();
    std::ofstream(path, std::ios::binary) << text;
    return path;
  }
  fs::path dir_;
};

// ---------------------------------------------------------------------------
// Hash
// ---------------------------------------------------------------------------

// Published FNV-1a 64-bit test vectors (Fowler–Noll–Vo reference suite).
TEST(Fnv1a64HexTest, MatchesPublishedVectors) {
  EXPECT_EQ(Fnv1a64Hex(""), "cbf29ce484222325");
  EXPECT_EQ(Fnv1a64Hex("a"), "af63dc4c8601ec8c");
  EXPECT_EQ(Fnv1a64Hex("foobar"), "85944171f73967e8");
}

// ---------------------------------------------------------------------------
// Built-ins
// ---------------------------------------------------------------------------

TEST(BuiltinMaterialTest, NamesResolveToBuiltinIds) {
  const std::vector<std::string> expected = {"Ti-Rakic1998-LD", "Ti-Rakic1998-BB", "TiO2-Bodurov2016",
                                             "TiO2-Devore1951-o", "air"};
  EXPECT_EQ(BuiltinMaterialNames(), expected);
  for (const std::string& name : BuiltinMaterialNames()) {
    auto m = MaterialFromSpec(name);
    EXPECT_EQ(m->Id(), "builtin:" + name);
    EXPECT_EQ(m->SourceHash(), "");
    if (name != "TiO2-Devore1951-o") {  // rutile data start at 430 nm
      EXPECT_LE(m->MinWavelengthNm(), 380.0) << name;
      EXPECT_GE(m->MaxWavelengthNm(), 780.0) << name;
    }
  }
}

// Documented ranges: Rakić fit range 0.1–6 eV, Bodurov 360–830 nm (extrapolated
// beyond the measured 405–635 nm), Devore 430–1530 nm, air 1 nm – 1 mm.
TEST(BuiltinMaterialTest, RangesAreTheDocumentedOnes) {
  auto ld = MaterialFromSpec("Ti-Rakic1998-LD");
  EXPECT_NEAR(ld->MinWavelengthNm(), 1239.84193 / 6.0, 1e-9);
  EXPECT_NEAR(ld->MaxWavelengthNm(), 1239.84193 / 0.1, 1e-9);
  auto bodurov = MaterialFromSpec("TiO2-Bodurov2016");
  EXPECT_DOUBLE_EQ(bodurov->MinWavelengthNm(), 360.0);
  EXPECT_DOUBLE_EQ(bodurov->MaxWavelengthNm(), 830.0);
  EXPECT_NO_THROW(bodurov->Index(360.0));
  ExpectInputError([&] { bodurov->Index(359.0); }, {"builtin:TiO2-Bodurov2016", "359 nm", "360-830 nm"});
  auto devore = MaterialFromSpec("TiO2-Devore1951-o");
  EXPECT_DOUBLE_EQ(devore->MinWavelengthNm(), 430.0);
  EXPECT_DOUBLE_EQ(devore->MaxWavelengthNm(), 1530.0);
  auto air = MaterialFromSpec("air");
  EXPECT_DOUBLE_EQ(air->MinWavelengthNm(), 1.0);
  EXPECT_DOUBLE_EQ(air->MaxWavelengthNm(), 1e6);
  EXPECT_EQ(air->Index(1.0), ComplexIndex(1.0, 0.0));
  EXPECT_EQ(air->Index(550.0), ComplexIndex(1.0, 0.0));
  EXPECT_EQ(air->Index(1e6), ComplexIndex(1.0, 0.0));
}

// Worked values from tests/data/optics/SOURCES.md (550 nm).
TEST(BuiltinMaterialTest, WorkedValuesAt550nm) {
  const ComplexIndex ld = MaterialFromSpec("Ti-Rakic1998-LD")->Index(550.0);
  EXPECT_NEAR(ld.real(), 1.7897, 2e-4);
  EXPECT_NEAR(ld.imag(), 3.0017, 2e-4);
  const ComplexIndex bb = MaterialFromSpec("Ti-Rakic1998-BB")->Index(550.0);
  EXPECT_NEAR(bb.real(), 1.874, 1e-3);
  EXPECT_NEAR(bb.imag(), 3.020, 1e-3);
  EXPECT_NEAR(MaterialFromSpec("TiO2-Bodurov2016")->Index(550.0).real(), 2.5287, 1e-4);
  EXPECT_NEAR(MaterialFromSpec("TiO2-Devore1951-o")->Index(550.0).real(), 2.6479, 1e-4);
  EXPECT_EQ(MaterialFromSpec("TiO2-Bodurov2016")->Index(550.0).imag(), 0.0);
}

// Rakić LD/BB built-ins vs the refractiveindex.info tables computed from the
// same models, every 5 nm over the visible.
void ExpectModelMatchesTableInVisible(const std::string& builtin, const std::string& file, double tol) {
  auto model = MaterialFromSpec(builtin);
  auto table = LoadRefractiveIndexInfoYaml(OpticsDir() + "/" + file);
  for (double lambda_nm = 380.0; lambda_nm <= 780.0; lambda_nm += 5.0) {
    const ComplexIndex a = model->Index(lambda_nm), b = table->Index(lambda_nm);
    EXPECT_NEAR(a.real(), b.real(), tol) << builtin << " n at " << lambda_nm << " nm";
    EXPECT_NEAR(a.imag(), b.imag(), tol) << builtin << " k at " << lambda_nm << " nm";
  }
}

TEST(BuiltinMaterialTest, RakicLorentzDrudeMatchesTableInVisible) {
  ExpectModelMatchesTableInVisible("Ti-Rakic1998-LD", "Ti_Rakic1998_LD.yml", kModelVsDenseTableAbs);
}

TEST(BuiltinMaterialTest, RakicBrendelBormannMatchesTableInVisible) {
  ExpectModelMatchesTableInVisible("Ti-Rakic1998-BB", "Ti_Rakic1998_BB.yml", kModelVsCoarseTableAbs);
}

// The same comparison at every table node inside the built-in range
// (248 nm – 12.4 µm): exercises the Faddeeva function over a wide range of
// arguments (BB) and the Drude term deep in the infrared (n, k up to ~50).
void ExpectModelMatchesTableAtNodes(const std::string& builtin, const std::string& file) {
  auto model = MaterialFromSpec(builtin);
  std::size_t compared = 0;
  for (const TableNode& node : ReadTabulatedNkNodes(OpticsDir() + "/" + file)) {
    if (node.lambda_nm < model->MinWavelengthNm() || node.lambda_nm > model->MaxWavelengthNm()) continue;
    const ComplexIndex a = model->Index(node.lambda_nm);
    EXPECT_TRUE(CloseRel(a.real(), node.n, kModelVsTableNodeRel))
        << builtin << " at " << node.lambda_nm << " nm: n " << a.real() << " vs table " << node.n;
    EXPECT_TRUE(CloseRel(a.imag(), node.k, kModelVsTableNodeRel))
        << builtin << " at " << node.lambda_nm << " nm: k " << a.imag() << " vs table " << node.k;
    ++compared;
  }
  EXPECT_GT(compared, 100u) << file;
}

TEST(BuiltinMaterialTest, RakicLorentzDrudeMatchesTableAtEveryNode) {
  ExpectModelMatchesTableAtNodes("Ti-Rakic1998-LD", "Ti_Rakic1998_LD.yml");
}

TEST(BuiltinMaterialTest, RakicBrendelBormannMatchesTableAtEveryNode) {
  ExpectModelMatchesTableAtNodes("Ti-Rakic1998-BB", "Ti_Rakic1998_BB.yml");
}

// Built-in Bodurov Sellmeier vs the YAML's formula 1 with the same coefficients.
TEST(BuiltinMaterialTest, BodurovMatchesYamlFormula) {
  auto builtin = MaterialFromSpec("TiO2-Bodurov2016");
  auto yaml = LoadRefractiveIndexInfoYaml(OpticsDir() + "/TiO2_Bodurov2016_anatase_nanoparticles.yml");
  EXPECT_NEAR(yaml->MinWavelengthNm(), 405.0, 1e-9);
  EXPECT_NEAR(yaml->MaxWavelengthNm(), 635.0, 1e-9);
  for (double lambda_nm = 405.0; lambda_nm <= 635.0; lambda_nm += 0.5) {
    const ComplexIndex a = builtin->Index(lambda_nm), b = yaml->Index(lambda_nm);
    EXPECT_NEAR(a.real(), b.real(), kSameFormulaAbs) << lambda_nm << " nm";
    EXPECT_EQ(a.imag(), 0.0);
    EXPECT_EQ(b.imag(), 0.0);
  }
}

// Built-in Devore ordinary ray vs the YAML's formula 4 with the same coefficients.
TEST(BuiltinMaterialTest, DevoreOrdinaryMatchesYamlFormula) {
  auto builtin = MaterialFromSpec("TiO2-Devore1951-o");
  auto yaml = LoadRefractiveIndexInfoYaml(OpticsDir() + "/TiO2_Devore1951_rutile_o.yml");
  EXPECT_NEAR(yaml->MinWavelengthNm(), builtin->MinWavelengthNm(), 1e-9);
  EXPECT_NEAR(yaml->MaxWavelengthNm(), builtin->MaxWavelengthNm(), 1e-9);
  for (double lambda_nm = 430.0; lambda_nm <= 1530.0; lambda_nm += 5.0)
    EXPECT_NEAR(builtin->Index(lambda_nm).real(), yaml->Index(lambda_nm).real(), kSameFormulaAbs) << lambda_nm;
}

// ---------------------------------------------------------------------------
// The 19 shared refractiveindex.info files vs their CSV companions
// ---------------------------------------------------------------------------

// Compares a material with the reference rows: n and k (7 digits) where the
// CSV gives them, k = 0 where the CSV gives n only, and an InputError where
// the CSV has no data (outside the source range).  Returns rows with n.
std::size_t ExpectMaterialMatchesReferenceRows(const Material& m, const std::vector<ReferenceRow>& rows,
                                               const std::string& what, bool empty_rows_throw) {
  std::size_t compared = 0;
  for (const ReferenceRow& row : rows) {
    if (!row.n) {
      if (empty_rows_throw) {
        EXPECT_THROW(m.Index(row.lambda_nm), InputError) << what << " at " << row.lambda_nm << " nm";
      }
      continue;
    }
    ComplexIndex N;
    try {
      N = m.Index(row.lambda_nm);
    } catch (const InputError& e) {
      ADD_FAILURE() << what << ": " << e.what();
      continue;
    }
    EXPECT_TRUE(CloseRel(N.real(), *row.n, kCsvRel))
        << what << " at " << row.lambda_nm << " nm: n " << N.real() << " vs CSV " << *row.n;
    if (row.k) {
      EXPECT_TRUE(CloseRel(N.imag(), *row.k, kCsvRel))
          << what << " at " << row.lambda_nm << " nm: k " << N.imag() << " vs CSV " << *row.k;
    } else {
      EXPECT_EQ(N.imag(), 0.0) << what << " at " << row.lambda_nm << " nm (n-only data)";
    }
    ++compared;
  }
  return compared;
}

TEST(SharedOpticsTest, EveryYamlMatchesItsCsvCompanion) {
  const std::vector<std::string> files = SharedYamlFiles();
  ASSERT_EQ(files.size(), 19u);
  for (const std::string& yml : files) {
    SCOPED_TRACE(yml);
    std::shared_ptr<const Material> m;
    ASSERT_NO_THROW(m = LoadRefractiveIndexInfoYaml(yml));
    EXPECT_EQ(m->Id(), "file:" + yml);
    EXPECT_EQ(m->SourceHash(), Fnv1a64Hex(ReadAll(yml)));
    const std::size_t compared =
        ExpectMaterialMatchesReferenceRows(*m, ReadReferenceCsv(CsvCompanion(yml)), yml, true);
    if (yml.find("Kischkat") != std::string::npos)
      EXPECT_EQ(compared, 0u);
    else
      EXPECT_GT(compared, 40u);  // the smallest, Bodurov 405–635 nm, has 47 rows
  }
}

// Kischkat 2012 covers 1.54–14.3 µm only: the visible is out of range.
TEST(SharedOpticsTest, KischkatHasNoVisibleData) {
  const std::string yml = OpticsDir() + "/TiO2_Kischkat2012_sputtered_film_MIR.yml";
  auto m = LoadRefractiveIndexInfoYaml(yml);
  EXPECT_NEAR(m->MinWavelengthNm(), 1538.46, 1e-6);
  EXPECT_NEAR(m->MaxWavelengthNm(), 14285.71, 1e-6);
  ExpectInputError([&] { m->Index(550.0); }, {yml, "550 nm", "1538.46-14285.71 nm"});
  const std::string csv = CsvCompanion(yml);
  ExpectInputError([&] { LoadNkCsv(csv); }, {csv, "no row"});
}

TEST(SharedOpticsTest, EveryCsvCompanionLoadsAndMatchesTheYaml) {
  for (const std::string& yml : SharedYamlFiles()) {
    if (yml.find("Kischkat") != std::string::npos) continue;  // CSV has no data (test above)
    SCOPED_TRACE(yml);
    const std::string csv = CsvCompanion(yml);
    std::shared_ptr<const Material> from_csv;
    ASSERT_NO_THROW(from_csv = LoadNkCsv(csv));
    auto from_yaml = LoadRefractiveIndexInfoYaml(yml);
    EXPECT_EQ(from_csv->Id(), "file:" + csv);
    EXPECT_EQ(from_csv->SourceHash(), Fnv1a64Hex(ReadAll(csv)));
    // The CSV material spans exactly its complete rows.
    const std::vector<ReferenceRow> rows = ReadReferenceCsv(csv);
    std::vector<ReferenceRow> complete;
    for (const ReferenceRow& r : rows)
      if (r.n) complete.push_back(r);
    ASSERT_FALSE(complete.empty());
    EXPECT_DOUBLE_EQ(from_csv->MinWavelengthNm(), complete.front().lambda_nm);
    EXPECT_DOUBLE_EQ(from_csv->MaxWavelengthNm(), complete.back().lambda_nm);
    // At its rows it agrees with the CSV text and with the YAML material.
    ExpectMaterialMatchesReferenceRows(*from_csv, rows, csv, true);
    for (const ReferenceRow& r : complete) {
      const ComplexIndex a = from_csv->Index(r.lambda_nm), b = from_yaml->Index(r.lambda_nm);
      EXPECT_TRUE(CloseRel(a.real(), b.real(), kCsvRel)) << r.lambda_nm << " nm: " << a << " vs " << b;
      EXPECT_TRUE(CloseRel(a.imag(), b.imag(), kCsvRel)) << r.lambda_nm << " nm: " << a << " vs " << b;
    }
  }
}

TEST(SharedOpticsTest, MaterialFromSpecLoadsFilesByExtension) {
  const std::string yml = OpticsDir() + "/Ti_Johnson1974.yml";
  auto from_yaml = MaterialFromSpec(yml, "--substrate");
  EXPECT_EQ(from_yaml->Id(), "file:" + yml);
  EXPECT_NEAR(from_yaml->Index(550.0).real(), 2.542, 1e-3);  // README table
  EXPECT_NEAR(from_yaml->Index(550.0).imag(), 3.435, 1e-3);
  auto from_csv = MaterialFromSpec(CsvCompanion(yml), "--substrate");
  EXPECT_EQ(from_csv->Id(), "file:" + CsvCompanion(yml));
  EXPECT_NEAR(from_csv->Index(550.0).real(), 2.542, 1e-3);
}

// ---------------------------------------------------------------------------
// YAML loader on hand-written files
// ---------------------------------------------------------------------------

// Formulas 2, 3 and 5 (1 and 4 are covered by Bodurov and Devore) against the
// formula definitions evaluated here, λ in µm.
TEST_F(MaterialFilesTest, YamlFormulas2To5) {
  const auto formula_file = [&](const std::string& name, int type, const std::string& coefficients) {
    return Write(name, "DATA:\n  - type: formula " + std::to_string(type) +
                           "\n    wavelength_range: 0.3 1.0\n    coefficients: " + coefficients + "\n");
  };
  auto sellmeier2 = LoadRefractiveIndexInfoYaml(formula_file("f2.yml", 2, "0.5 1.0 0.01"));
  auto polynomial = LoadRefractiveIndexInfoYaml(formula_file("f3.yml", 3, "2.0 0.5 2 0.01 -2"));
  auto riinfo = LoadRefractiveIndexInfoYaml(formula_file("f4.yml", 4, "3 0.2 2 0.1 2 0.05 0 0.2 1 0.01 -2"));
  auto cauchy = LoadRefractiveIndexInfoYaml(formula_file("f5.yml", 5, "1.5 0.01 -2"));
  EXPECT_DOUBLE_EQ(cauchy->MinWavelengthNm(), 300.0);
  EXPECT_DOUBLE_EQ(cauchy->MaxWavelengthNm(), 1000.0);
  for (double lambda_nm : {300.0, 450.0, 550.0, 1000.0}) {
    const double l = lambda_nm / 1000.0, l2 = l * l;
    EXPECT_NEAR(sellmeier2->Index(lambda_nm).real(), std::sqrt(1 + 0.5 + 1.0 * l2 / (l2 - 0.01)), 1e-12);
    EXPECT_NEAR(polynomial->Index(lambda_nm).real(), std::sqrt(2.0 + 0.5 * l2 + 0.01 / l2), 1e-12);
    EXPECT_NEAR(riinfo->Index(lambda_nm).real(),
                std::sqrt(3 + 0.2 * l2 / (l2 - 0.01) + 0.05 / (l2 - 0.2) + 0.01 / l2), 1e-12);
    EXPECT_NEAR(cauchy->Index(lambda_nm).real(), 1.5 + 0.01 / l2, 1e-12);
    EXPECT_EQ(cauchy->Index(lambda_nm).imag(), 0.0);
  }
}

// A formula n plus a tabulated k: k is interpolated, the range is the
// intersection, and the range error names both parts' ranges.
TEST_F(MaterialFilesTest, YamlFormulaPlusTabulatedKUsesIntersection) {
  const std::string path = Write("fk.yml",
                                 "DATA:\n"
                                 "  - type: formula 5\n"
                                 "    wavelength_range: 0.3 0.9\n"
                                 "    coefficients: 2.0\n"
                                 "  - type: tabulated k\n"
                                 "    data: |\n"
                                 "        0.40 0.10\n"
                                 "        0.60 0.30\n"
                                 "        1.00 0.70\n");
  auto m = LoadRefractiveIndexInfoYaml(path);
  EXPECT_DOUBLE_EQ(m->MinWavelengthNm(), 400.0);
  EXPECT_DOUBLE_EQ(m->MaxWavelengthNm(), 900.0);
  EXPECT_NEAR(m->Index(500.0).real(), 2.0, 1e-15);
  EXPECT_NEAR(m->Index(500.0).imag(), 0.2, 1e-12);
  EXPECT_NEAR(m->Index(900.0).imag(), 0.6, 1e-12);
  ExpectInputError([&] { m->Index(350.0); }, {path, "350 nm", "400-900 nm", "300-900 nm", "400-1000 nm"});
}

TEST_F(MaterialFilesTest, YamlTabulatedNAndKAreCombined) {
  const std::string path = Write("nk.yml",
                                 "DATA:\n"
                                 "  - type: tabulated n\n"
                                 "    data: |\n"
                                 "        0.5 2.0\n"
                                 "        0.6 2.2\n"
                                 "  - type: tabulated k\n"
                                 "    data: |\n"
                                 "        0.5 0.01\n"
                                 "        0.6 0.03\n");
  auto m = LoadRefractiveIndexInfoYaml(path);
  EXPECT_NEAR(m->Index(550.0).real(), 2.1, 1e-12);
  EXPECT_NEAR(m->Index(550.0).imag(), 0.02, 1e-12);
}

// ---------------------------------------------------------------------------
// CSV loader on hand-written files
// ---------------------------------------------------------------------------

TEST_F(MaterialFilesTest, CsvToleratesWhitespaceAndCrlf) {
  const std::string path = Write("ws.csv", " wavelength_nm , n ,k \r\n500, 2.0 ,0.1\r\n600,2.2, 0.3 \r\n\r\n");
  auto m = LoadNkCsv(path);
  EXPECT_DOUBLE_EQ(m->MinWavelengthNm(), 500.0);
  EXPECT_DOUBLE_EQ(m->MaxWavelengthNm(), 600.0);
  EXPECT_NEAR(m->Index(550.0).real(), 2.1, 1e-12);
  EXPECT_NEAR(m->Index(550.0).imag(), 0.2, 1e-12);
  EXPECT_EQ(m->SourceHash(), Fnv1a64Hex(ReadAll(path)));
}

// Whole k column empty: n-only data, k = 0; empty leading/trailing rows only
// shrink the range.
TEST_F(MaterialFilesTest, CsvEmptyKColumnMeansNOnly) {
  auto m = LoadNkCsv(Write("nonly.csv", "wavelength_nm,n,k\n400,,\n500,2.0,\n600,2.2,\n700,,\n"));
  EXPECT_DOUBLE_EQ(m->MinWavelengthNm(), 500.0);
  EXPECT_DOUBLE_EQ(m->MaxWavelengthNm(), 600.0);
  EXPECT_EQ(m->Index(550.0).imag(), 0.0);
  EXPECT_THROW(m->Index(450.0), InputError);
}

// k given in some rows: only rows with both n and k are usable.
TEST_F(MaterialFilesTest, CsvPartialKRestrictsRange) {
  auto m = LoadNkCsv(Write("partial.csv", "wavelength_nm,n,k\n400,1.9,\n500,2.0,0.1\n600,2.2,0.3\n700,2.3,\n"));
  EXPECT_DOUBLE_EQ(m->MinWavelengthNm(), 500.0);
  EXPECT_DOUBLE_EQ(m->MaxWavelengthNm(), 600.0);
  EXPECT_NEAR(m->Index(600.0).imag(), 0.3, 1e-15);
}

// An incomplete row between complete rows is refused (no interpolation across holes).
TEST_F(MaterialFilesTest, CsvHoleBetweenCompleteRowsThrows) {
  const std::string path = Write("hole.csv", "wavelength_nm,n,k\n400,1.9,0.1\n500,2.0,\n600,2.2,0.3\n");
  ExpectInputError([&] { LoadNkCsv(path); }, {path, "line 3", "contiguous"});
  const std::string n_hole = Write("nhole.csv", "wavelength_nm,n,k\n400,1.9,\n500,,\n600,2.2,\n");
  ExpectInputError([&] { LoadNkCsv(n_hole); }, {n_hole, "line 3", "lacks n"});
}

// ---------------------------------------------------------------------------
// Errors: one-line InputErrors naming the file (or option)
// ---------------------------------------------------------------------------

TEST_F(MaterialFilesTest, MissingFileThrows) {
  const std::string yml = (dir_ / "missing.yml").string();
  const std::string csv = (dir_ / "missing.csv").string();
  ExpectInputError([&] { LoadRefractiveIndexInfoYaml(yml); }, {yml});
  ExpectInputError([&] { LoadNkCsv(csv); }, {csv});
  ExpectInputError([&] { MaterialFromSpec(yml, "--film"); }, {"--film", yml, "does not exist"});
}

// The loaders name what is wrong with the path as every reader does
// (common/core/input_file.h; before, a loop of links or a folder was "no such
// file"), and a file larger than the memory limit is not read.
TEST_F(MaterialFilesTest, LoadersNameThePathProblemAndTheMemoryLimit) {
  fs::create_symlink(dir_ / "loop2.csv", dir_ / "loop1.csv");
  fs::create_symlink(dir_ / "loop1.csv", dir_ / "loop2.csv");
  const std::string loop = (dir_ / "loop1.csv").string();
  EXPECT_EQ(ExpectInputError([&] { LoadNkCsv(loop); }, {}), loop + ": the path is a loop of symbolic links");
  fs::create_directories(dir_ / "folder.yml");
  const std::string folder = (dir_ / "folder.yml").string();
  EXPECT_EQ(ExpectInputError([&] { LoadRefractiveIndexInfoYaml(folder); }, {}),
            folder + ": the path is a folder, not a file");
  const std::string csv = Write("nk.csv", "wavelength_nm,n,k\n400,2.5,0.1\n800,2.4,0.2\n");  // 42 bytes
  ASSERT_EQ(fs::file_size(csv), 42u);
  EXPECT_EQ(ExpectInputError([&] { LoadNkCsv(csv, ReadLimits{41}); }, {}),
            csv + ": the material file holds 42 bytes (42 bytes), above the memory limit 41 bytes; raise the limit "
                  "if the file is sound");
  ExpectInputError([&] { MaterialFromSpec(csv, "--film", ReadLimits{41}); }, {"--film: " + csv, "holds 42 bytes"});
  EXPECT_DOUBLE_EQ(LoadNkCsv(csv, ReadLimits{42})->Index(400).real(), 2.5);
}

TEST_F(MaterialFilesTest, MalformedYamlThrows) {
  const std::string not_yaml = Write("bad.yml", "DATA: [unclosed\n  - type: {\n");
  ExpectInputError([&] { LoadRefractiveIndexInfoYaml(not_yaml); }, {not_yaml, "not valid YAML"});
  const std::string scalar = Write("scalar.yml", "just some text\n");
  ExpectInputError([&] { LoadRefractiveIndexInfoYaml(scalar); }, {scalar, "DATA"});
  const std::string no_data = Write("nodata.yml", "REFERENCES: nobody\n");
  ExpectInputError([&] { LoadRefractiveIndexInfoYaml(no_data); }, {no_data, "no DATA"});
  const std::string columns =
      Write("columns.yml", "DATA:\n  - type: tabulated nk\n    data: |\n        0.5 2.0 0.1\n        0.6 2.1\n");
  ExpectInputError([&] { LoadRefractiveIndexInfoYaml(columns); }, {columns, "data row 2", "expected 3 numbers"});
  const std::string text =
      Write("text.yml", "DATA:\n  - type: tabulated n\n    data: |\n        0.5 2.0\n        0.6 abc\n");
  ExpectInputError([&] { LoadRefractiveIndexInfoYaml(text); }, {text, "'abc' is not a number"});
  const std::string nan =
      Write("nan.yml", "DATA:\n  - type: tabulated nk\n    data: |\n        0.5 nan 0.1\n        0.6 2.1 0.1\n");
  ExpectInputError([&] { LoadRefractiveIndexInfoYaml(nan); }, {nan, "non-finite", "nan"});
  const std::string descending =
      Write("desc.yml", "DATA:\n  - type: tabulated n\n    data: |\n        0.6 2.0\n        0.5 2.1\n");
  ExpectInputError([&] { LoadRefractiveIndexInfoYaml(descending); }, {descending, "ascending"});
  const std::string only_k = Write("onlyk.yml", "DATA:\n  - type: tabulated k\n    data: |\n        0.5 0.1\n");
  ExpectInputError([&] { LoadRefractiveIndexInfoYaml(only_k); }, {only_k, "no n"});
  // Through MaterialFromSpec the message also names the option.
  ExpectInputError([&] { MaterialFromSpec(not_yaml, "--substrate"); }, {"--substrate", not_yaml});
}

TEST_F(MaterialFilesTest, UnknownFormulaTypeThrows) {
  const std::string path =
      Write("f9.yml", "DATA:\n  - type: formula 9\n    wavelength_range: 0.3 1.0\n    coefficients: 1 2 3\n");
  ExpectInputError([&] { LoadRefractiveIndexInfoYaml(path); }, {path, "'formula 9'", "supported"});
  const std::string other = Write("other.yml", "DATA:\n  - type: tabulated n2\n    data: |\n        0.5 1e-19\n");
  ExpectInputError([&] { LoadRefractiveIndexInfoYaml(other); }, {other, "'tabulated n2'"});
}

TEST_F(MaterialFilesTest, CsvBadHeaderThrows) {
  const std::string path = Write("header.csv", "lambda,n,k\n500,2.0,0.1\n");
  ExpectInputError([&] { LoadNkCsv(path); }, {path, "wavelength_nm,n,k", "lambda,n,k"});
}

TEST_F(MaterialFilesTest, CsvNanThrows) {
  const std::string path = Write("nan.csv", "wavelength_nm,n,k\n500,2.0,0.1\n600,NaN,0.1\n");
  ExpectInputError([&] { LoadNkCsv(path); }, {path, "line 3", "NaN"});
}

TEST_F(MaterialFilesTest, CsvNonAscendingThrows) {
  const std::string path = Write("order.csv", "wavelength_nm,n,k\n500,2.0,0.1\n600,2.1,0.1\n600,2.2,0.1\n");
  ExpectInputError([&] { LoadNkCsv(path); }, {path, "line 4", "ascending"});
}

TEST_F(MaterialFilesTest, CsvMalformedRowsThrow) {
  const std::string fields = Write("fields.csv", "wavelength_nm,n,k\n500,2.0\n");
  ExpectInputError([&] { LoadNkCsv(fields); }, {fields, "line 2", "3 comma-separated"});
  const std::string text = Write("text.csv", "wavelength_nm,n,k\n500,2.0,x\n");
  ExpectInputError([&] { LoadNkCsv(text); }, {text, "'x' is not a number"});
  const std::string empty = Write("empty.csv", "wavelength_nm,n,k\n");
  ExpectInputError([&] { LoadNkCsv(empty); }, {empty, "no data rows"});
}

TEST_F(MaterialFilesTest, OutOfRangeWavelengthNamesBothRanges) {
  const std::string path = Write("range.csv", "wavelength_nm,n,k\n500,2.0,0.1\n600,2.2,0.3\n");
  auto m = LoadNkCsv(path);
  ExpectInputError([&] { m->Index(700.0); }, {path, "700 nm", "500-600 nm"});
  WavelengthGrid grid = WavelengthGrid::Make(380, 5, 780);
  ExpectInputError([&] { SampleIndex(*m, grid); }, {"file:" + path, "380-780 nm", "500-600 nm"});
}

TEST(MaterialFromSpecTest, UnknownBuiltinNamesTheOption) {
  ExpectInputError([] { MaterialFromSpec("Ti-Unobtainium", "--substrate"); },
                   {"--substrate", "unknown material 'Ti-Unobtainium'", "Ti-Rakic1998-LD", "air",
                    ".yml"});
  ExpectInputError([] { MaterialFromSpec("AIR"); }, {"material", "'AIR'"});  // case-sensitive
}

// ---------------------------------------------------------------------------
// ScaleIndex and SampleIndex
// ---------------------------------------------------------------------------

TEST(ScaleIndexTest, MultipliesNAndK) {
  auto base = MaterialFromSpec("Ti-Rakic1998-LD");
  auto scaled = ScaleIndex(base, 1.1);
  for (double lambda_nm : {380.0, 550.0, 780.0}) {
    const ComplexIndex a = base->Index(lambda_nm), b = scaled->Index(lambda_nm);
    EXPECT_NEAR(b.real(), 1.1 * a.real(), 1e-14);
    EXPECT_NEAR(b.imag(), 1.1 * a.imag(), 1e-14);
  }
  EXPECT_EQ(scaled->Id(), "builtin:Ti-Rakic1998-LD*scale=1.1");
  EXPECT_EQ(ScaleIndex(MaterialFromSpec("TiO2-Bodurov2016"), 1.05)->Id(), "builtin:TiO2-Bodurov2016*scale=1.05");
  EXPECT_EQ(scaled->MinWavelengthNm(), base->MinWavelengthNm());
  EXPECT_EQ(scaled->MaxWavelengthNm(), base->MaxWavelengthNm());
  EXPECT_EQ(scaled->SourceHash(), base->SourceHash());
}

TEST(ScaleIndexTest, RejectsNonPositiveAndNonFiniteScales) {
  auto base = MaterialFromSpec("TiO2-Bodurov2016");
  for (double scale : {0.0, -1.0, std::nan(""), HUGE_VAL})
    EXPECT_THROW(ScaleIndex(base, scale), InputError) << scale;
}

// ---------------------------------------------------------------------------
// BruggemanMix
// ---------------------------------------------------------------------------

// Residual of the two-phase Bruggeman equation (Bruggeman 1935) for the mixed
// permittivity eps: f (ε_v − ε)/(ε_v + 2ε) + (1 − f)(ε_b − ε)/(ε_b + 2ε).
ComplexIndex BruggemanResidual(ComplexIndex eps_b, double eps_v, double f, ComplexIndex eps) {
  return f * (eps_v - eps) / (eps_v + 2.0 * eps) + (1.0 - f) * (eps_b - eps) / (eps_b + 2.0 * eps);
}

// Tolerances: the mixed N solves the Bruggeman equation to round-off; the
// second-order one-sided difference at h = 1e-3 is exact to O(h²) ≈ 1e-6,
// far below the 1e-4 asked of the dilute (Maxwell Garnett) limit.
constexpr double kBruggemanResidualAbs = 1e-12;
constexpr double kDiluteSlopeRel = 1e-4;
const std::vector<double> kMixWavelengthsNm = {380.0, 450.0, 550.0, 650.0, 780.0};

TEST(BruggemanMixTest, ZeroVoidFractionIsTheBase) {
  for (const char* name : {"TiO2-Bodurov2016", "Ti-Rakic1998-LD"}) {
    auto base = MaterialFromSpec(name);
    auto mixed = BruggemanMix(base, 0.0);
    for (double lambda_nm : kMixWavelengthsNm) {
      const ComplexIndex a = base->Index(lambda_nm), b = mixed->Index(lambda_nm);
      EXPECT_NEAR(b.real(), a.real(), 1e-12) << name << " " << lambda_nm;
      EXPECT_NEAR(b.imag(), a.imag(), 1e-12) << name << " " << lambda_nm;
    }
  }
}

TEST(BruggemanMixTest, NearlyAllVoidTendsToTheVoidIndex) {
  for (double void_index : {1.0, 1.33}) {
    for (const char* name : {"TiO2-Bodurov2016", "Ti-Rakic1998-LD"}) {
      auto mixed = BruggemanMix(MaterialFromSpec(name), 0.999999, void_index);
      for (double lambda_nm : kMixWavelengthsNm) {
        const ComplexIndex N = mixed->Index(lambda_nm);
        EXPECT_NEAR(N.real(), void_index, 1e-5) << name << " " << lambda_nm;
        EXPECT_NEAR(N.imag(), 0.0, 1e-5) << name << " " << lambda_nm;
      }
    }
  }
}

TEST(BruggemanMixTest, SolvesTheBruggemanEquation) {
  for (const char* name : {"TiO2-Bodurov2016", "Ti-Rakic1998-LD"}) {
    auto base = MaterialFromSpec(name);
    for (double void_index : {1.0, 1.33}) {
      for (double f : {0.1, 0.3, 0.6}) {
        auto mixed = BruggemanMix(base, f, void_index);
        for (double lambda_nm : kMixWavelengthsNm) {
          const ComplexIndex N_base = base->Index(lambda_nm), N = mixed->Index(lambda_nm);
          const ComplexIndex r = BruggemanResidual(N_base * N_base, void_index * void_index, f, N * N);
          EXPECT_LT(std::abs(r), kBruggemanResidualAbs) << name << " f=" << f << " " << lambda_nm;
          EXPECT_GE(N.imag(), 0.0) << name << " f=" << f << " " << lambda_nm;
          EXPECT_GT(N.real(), 0.0) << name << " f=" << f << " " << lambda_nm;
        }
      }
    }
  }
  // The absorbing base really absorbs, and so does the mix (k between 0 and k_base).
  auto ti = MaterialFromSpec("Ti-Rakic1998-LD");
  const double k_base = ti->Index(550.0).imag();
  const double k_mix = BruggemanMix(ti, 0.3)->Index(550.0).imag();
  EXPECT_GT(k_base, 0.5);
  EXPECT_GT(k_mix, 0.0);
  EXPECT_LT(k_mix, k_base);
}

TEST(BruggemanMixTest, TiO2IndexFallsMonotonicallyWithVoidFraction) {
  auto base = MaterialFromSpec("TiO2-Bodurov2016");
  for (double lambda_nm : kMixWavelengthsNm) {
    double previous_n = base->Index(lambda_nm).real();
    for (int i = 1; i < 100; ++i) {
      const double f = 0.01 * i;
      const ComplexIndex N = BruggemanMix(base, f)->Index(lambda_nm);
      EXPECT_LT(N.real(), previous_n) << "f=" << f << " " << lambda_nm;
      EXPECT_GE(N.imag(), 0.0) << "f=" << f << " " << lambda_nm;
      EXPECT_GT(N.real(), 1.0) << "f=" << f << " " << lambda_nm;
      previous_n = N.real();
    }
  }
}

// Independent check: for dilute voids Bruggeman and Maxwell Garnett agree to
// first order in f, dε/df(0) = 3 ε_b (ε_v − ε_b)/(ε_v + 2 ε_b).  The slope is
// taken numerically from the mixed material alone.
TEST(BruggemanMixTest, DiluteLimitMatchesMaxwellGarnettSlope) {
  constexpr double h = 1e-3;
  for (const char* name : {"TiO2-Bodurov2016", "Ti-Rakic1998-LD"}) {
    auto base = MaterialFromSpec(name);
    for (double void_index : {1.0, 1.33}) {
      auto eps_at = [&](double f, double lambda_nm) {
        const ComplexIndex N = BruggemanMix(base, f, void_index)->Index(lambda_nm);
        return N * N;
      };
      for (double lambda_nm : kMixWavelengthsNm) {
        // Second-order one-sided difference (f < 0 is not allowed).
        const ComplexIndex slope =
            (-3.0 * eps_at(0.0, lambda_nm) + 4.0 * eps_at(h, lambda_nm) - eps_at(2.0 * h, lambda_nm)) / (2.0 * h);
        const ComplexIndex N_base = base->Index(lambda_nm);
        const ComplexIndex eps_b = N_base * N_base;
        const double eps_v = void_index * void_index;
        const ComplexIndex expected = 3.0 * eps_b * (eps_v - eps_b) / (eps_v + 2.0 * eps_b);
        EXPECT_LE(std::abs(slope - expected), kDiluteSlopeRel * std::abs(expected))
            << name << " void_index=" << void_index << " " << lambda_nm << ": " << slope << " vs " << expected;
      }
    }
  }
}

TEST(BruggemanMixTest, IdAndRangeFollowTheBase) {
  auto base = MaterialFromSpec("TiO2-Bodurov2016");
  auto mixed = BruggemanMix(base, 0.3);
  EXPECT_EQ(mixed->Id(), "builtin:TiO2-Bodurov2016*bruggeman(void=0.3)");
  EXPECT_EQ(BruggemanMix(ScaleIndex(base, 1.05), 0.25)->Id(),
            "builtin:TiO2-Bodurov2016*scale=1.05*bruggeman(void=0.25)");
  EXPECT_EQ(BruggemanMix(base, 0.3, 1.33)->Id(), "builtin:TiO2-Bodurov2016*bruggeman(void=0.3,void_index=1.33)");
  EXPECT_EQ(mixed->MinWavelengthNm(), base->MinWavelengthNm());
  EXPECT_EQ(mixed->MaxWavelengthNm(), base->MaxWavelengthNm());
  EXPECT_EQ(mixed->SourceHash(), base->SourceHash());
  ExpectInputError([&] { mixed->Index(359.0); }, {"builtin:TiO2-Bodurov2016", "359 nm", "360-830 nm"});
}

TEST(BruggemanMixTest, RejectsBadFractionsAndVoidIndices) {
  auto base = MaterialFromSpec("TiO2-Bodurov2016");
  for (double f : {-0.1, 1.0, std::nan(""), HUGE_VAL})
    EXPECT_THROW(BruggemanMix(base, f), InputError) << f;
  ExpectInputError([&] { BruggemanMix(base, -0.1); }, {"builtin:TiO2-Bodurov2016", "void fraction", "[0, 1)", "-0.1"});
  ExpectInputError([&] { BruggemanMix(base, 1.0); }, {"void fraction", "got 1"});
  ExpectInputError([&] { BruggemanMix(base, 0.3, 0.5); }, {"void index", ">= 1", "got 0.5"});
  EXPECT_THROW(BruggemanMix(base, 0.3, std::nan("")), InputError);
}

TEST(SampleIndexTest, SamplesEveryGridWavelength) {
  auto m = MaterialFromSpec("Ti-Rakic1998-BB");
  const WavelengthGrid grid = WavelengthGrid::Make(380, 5, 780);
  const std::vector<ComplexIndex> N = SampleIndex(*m, grid);
  ASSERT_EQ(N.size(), 81u);
  for (std::size_t i = 0; i < N.size(); ++i) EXPECT_EQ(N[i], m->Index(grid.at(i)));
}

TEST(SampleIndexTest, GridBeyondRangeThrows) {
  auto m = MaterialFromSpec("TiO2-Devore1951-o");
  ExpectInputError([&] { SampleIndex(*m, WavelengthGrid::Make(380, 5, 780)); },
                   {"builtin:TiO2-Devore1951-o", "380-780 nm", "430-1530 nm"});
  auto scaled = ScaleIndex(MaterialFromSpec("TiO2-Bodurov2016"), 0.9);
  ExpectInputError([&] { SampleIndex(*scaled, WavelengthGrid::Make(300, 10, 800)); },
                   {"builtin:TiO2-Bodurov2016*scale=0.9", "300-800 nm", "360-830 nm"});
}

// Impossible media: k < 0 amplifies (L* 127-222 in a table), n = 0
// leaves no valid node, n < 0 is no medium; refused with the wavelength.
TEST(SampleIndexTest, ImpossibleIndicesAreRefusedWithTheWavelength) {
  const std::vector<double> nm = {400, 500, 600};
  for (const auto& [n, k, says] : {std::tuple<double, double, const char*>{1.5, -0.2, "N = 1.5 + -0.2i at 500 nm"},
                                   {0.0, 0.1, "N = 0 + 0.1i at 500 nm"},
                                   {-2.0, 0.0, "N = -2 + 0i at 500 nm"}}) {
    auto m = MaterialFromSamples("test:bad", "h", nm, {1.5, n, 1.5}, {0.0, k, 0.0});
    ExpectInputError([&] { SampleIndex(*m, WavelengthGrid::Make(400, 100, 600)); },
                     {"test:bad", says, "expected n > 0 and k >= 0"});
  }
}

// A formula that leaves the real axis (n² < 0) is an InputError, not a NaN.
TEST_F(MaterialFilesTest, FormulaWithNegativeNSquaredThrows) {
  const std::string path =
      Write("neg.yml", "DATA:\n  - type: formula 3\n    wavelength_range: 0.3 1.0\n    coefficients: -1\n");
  auto m = LoadRefractiveIndexInfoYaml(path);
  ExpectInputError([&] { m->Index(500.0); }, {path, "500 nm"});
  ExpectInputError([&] { SampleIndex(*m, WavelengthGrid::Make(400, 10, 600)); }, {path});
}

}  // namespace
}  // namespace filmcolor
