// Fuzz target: CSV material files with the header wavelength_nm,n,k
// (common/io/material_file.h, LoadNkCsv, and its partial-column rule in
// material_file.cpp).  The bytes are written as "material.csv" and loaded; a
// material that loads must keep the promises of material_promises.h.
// Seeds: tests/data/optics files and the partial-column cases.
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/io/material_file.h"
#include "fuzz_target.h"
#include "material_promises.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = filmcolor_fuzz::WriteScratchFile("material.csv", data, size);
  return filmcolor_fuzz::RefusingInputErrors(
      [&] { filmcolor_fuzz::CheckMaterialPromises(filmcolor::LoadNkCsv(path)); });
}
