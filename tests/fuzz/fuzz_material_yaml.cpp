// Fuzz target: refractiveindex.info YAML material files (common/io/
// material_file.h, LoadRefractiveIndexInfoYaml: tabulated nk/n/k and formulas
// 1-5).  The bytes are written as "material.yml" and loaded; a material that
// loads must keep the promises of material_promises.h.  yaml-cpp's own
// exceptions must come out as InputErrors.  Seeds: tests/data/optics files.
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/io/material_file.h"
#include "fuzz_target.h"
#include "material_promises.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = filmcolor_fuzz::WriteScratchFile("material.yml", data, size);
  return filmcolor_fuzz::RefusingInputErrors(
      [&] { filmcolor_fuzz::CheckMaterialPromises(filmcolor::LoadRefractiveIndexInfoYaml(path)); });
}
