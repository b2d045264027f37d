// Fuzz target: invert's list file (invert/batch.h, ParseImageList).  A list
// that parses must keep its promises: at least one frame, each with an image,
// no field holding a control character, and list lines in increasing order.
// Seeds: corpus/image_list (plain, with height maps and comments, with a
// UTF-8 byte-order mark and CRLF line ends).
#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>

#include "fuzz_target.h"
#include "invert/batch.h"

namespace {

bool Printable(const std::string& field) {
  for (const char ch : field)
    if ((static_cast<unsigned char>(ch) < 0x20 && ch != '\t') || ch == 0x7f) return false;
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  return filmcolor_fuzz::RefusingInputErrors([&] {
    std::istringstream in(text);
    const std::vector<filmcolor::BatchFrame> frames = filmcolor::ParseImageList(in, "list.txt", "base");
    filmcolor_fuzz::CheckPromise(!frames.empty(), "an accepted list has a frame");
    int previous_line = 0;
    for (const filmcolor::BatchFrame& f : frames) {
      filmcolor_fuzz::CheckPromise(!f.image.empty() && Printable(f.image) && Printable(f.height),
                                   "every frame has an image, and no field holds a control character");
      filmcolor_fuzz::CheckPromise(f.line > previous_line, "frames come in the order of their lines");
      previous_line = f.line;
    }
  });
}
