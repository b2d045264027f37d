// OpenCV's headers (core and imgproc: the only modules the project uses; image
// files go through common/io/image_codecs.h) are not clean under this
// project's warning set; include them through this file only.
#pragma once

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wconversion"
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wpedantic"
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#pragma GCC diagnostic pop
