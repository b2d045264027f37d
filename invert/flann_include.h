// FLANN 1.9's headers are not clean under this project's warning set; include
// them through this file only.
#pragma once

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wconversion"
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wunused-parameter"
#include <flann/flann.hpp>
#pragma GCC diagnostic pop
