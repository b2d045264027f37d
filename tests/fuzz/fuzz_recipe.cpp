// Fuzz target: lutgen recipes (TOML files with a [table] section, read by
// CLI11 through `lutgen table --config FILE`; lutgen/lutgen_app.cpp).  There
// is no parse-only entry point, so the recipe goes through RunLutgen itself,
// with the command line pinning what would make a run costly or write outside
// the scratch folder (the command line wins over the recipe):
//   --out SCRATCH/recipe.h5 --chart "" --threads 1 --step-check-pairs 0 --quiet
//   --max-memory 0.0001 (GiB: a grid of more than ~4000 nodes is refused)
// A recipe is then refused (a non-zero exit with a message on stderr: 1 for
// an InputError, 2 or CLI11's 1xx codes for the command line) or makes a small
// table (exit 0).  Exit 3 or "lutgen: internal error" on stderr (an exception
// that is not an InputError) and any escaping exception are findings.  Seeds: a copy
// of tables/nd-sheet-82.5V.toml and small recipes in corpus/recipe.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include "fuzz_target.h"
#include "lutgen/lutgen_app.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string recipe = filmcolor_fuzz::WriteScratchFile("recipe.toml", data, size);
  const std::string table = (filmcolor_fuzz::ScratchDir::Get().path() / "recipe.h5").string();
  const std::vector<std::string> args = {"lutgen",  "table",  "--config", recipe,  "--out",
                                         table,     "--chart", "",         "--threads", "1",
                                         "--step-check-pairs", "0", "--quiet", "--max-memory", "0.0001"};
  std::ostringstream out, err;
  const int code = filmcolor::RunLutgen(args, out, err);
  std::error_code ec;
  std::filesystem::remove(table, ec);
  const bool internal_error = code == 3 || err.str().rfind("lutgen: internal error", 0) == 0;
  if (!internal_error && (code == 0 || !err.str().empty())) {
    if (code != 0) ++filmcolor_fuzz::refused_inputs;
    return 0;
  }
  std::cerr << "fuzz_recipe: lutgen exited " << code << (internal_error ? " with an internal error" : " silently")
            << ":\n" << err.str();
  std::abort();
}
