// The straightforward design as a whole process (bench/straightforward.h):
// reads the image and the whole table, builds the kd-tree over every valid
// node and queries every pixel.  It writes nothing, so its time is a lower
// bound of what that design costs the user; bench/end_to_end.py compares
// `invert` with it in the same run.
//
//   build/bench/bench_straightforward IMAGE TABLE GAIN [DE00.f32]
//
// DE00.f32 receives each pixel's ΔE00 (float32, row-major, native order)
// for the comparison of answers.
#include <chrono>
#include <fstream>
#include <cstdlib>
#include <iostream>
#include <string>

#include "bench/straightforward.h"
#include "common/core/errors.h"
#include "common/core/timing.h"
#include "common/io/table_io.h"

int main(int argc, char** argv) {
  using namespace filmcolor;
  if (argc != 4 && argc != 5) {
    std::cerr << "usage: bench_straightforward IMAGE TABLE GAIN [DE00.f32]\n";
    return 2;
  }
  try {
    const auto t0 = std::chrono::steady_clock::now();
    const RgbImage image = LoadRgbImage(argv[1]);
    const Table table = ReadTableHdf5(argv[2]);
    const double read_s = SecondsSince(t0);
    const Straightforward s = RunStraightforward(table, image, std::atof(argv[3]), image.pixel_count());
    std::cout << "pixels: " << s.pixels << "\nread_s: " << read_s << "\nquery_s: " << s.seconds
              << "\ntotal_s: " << SecondsSince(t0) << "\n";
    if (argc == 5) {
      std::ofstream out(argv[4], std::ios::binary);
      out.write(reinterpret_cast<const char*>(s.delta_e00.data()),
                static_cast<std::streamsize>(s.delta_e00.size() * sizeof(float)));
      if (!out) throw InputError(std::string(argv[4]) + ": cannot write");
    }
    return 0;
  } catch (const InputError& e) {
    std::cerr << "bench_straightforward: " << e.what() << "\n";
    return 1;
  }
}
