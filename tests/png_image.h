// A PNG read back as RGBA pixels, for the tests that check a rendered page or
// plot has ink where it should (the report's, the console's screenshot).
#pragma once

#include <png.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <vector>

namespace tensorcal::testing {

struct Image {
  int w = 0, h = 0;
  std::vector<unsigned char> rgba;
  // Pixels within `tol` of the colour on every channel.
  long Count(int r, int g, int b, int tol = 6) const {
    long n = 0;
    for (size_t k = 0; k + 3 < rgba.size(); k += 4)
      if (std::abs(rgba[k] - r) <= tol && std::abs(rgba[k + 1] - g) <= tol &&
          std::abs(rgba[k + 2] - b) <= tol)
        ++n;
    return n;
  }
  // Share of pixels in a box that are not near-white.
  double Ink(int x, int y, int bw, int bh) const {
    long ink = 0, all = 0;
    for (int j = std::max(y, 0); j < std::min(y + bh, h); ++j) {
      for (int i = std::max(x, 0); i < std::min(x + bw, w); ++i) {
        const unsigned char* p = &rgba[4 * (size_t(j) * w + i)];
        ++all;
        if (p[0] < 235 || p[1] < 235 || p[2] < 235) ++ink;
      }
    }
    return all ? double(ink) / all : 0;
  }
};

// The file's pixels; an empty image when it cannot be read as a PNG.
inline Image ReadPng(const std::filesystem::path& path) {
  Image img;
  png_image pi{};
  pi.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&pi, path.c_str())) return img;
  pi.format = PNG_FORMAT_RGBA;
  img.rgba.resize(PNG_IMAGE_SIZE(pi));
  if (!png_image_finish_read(&pi, nullptr, img.rgba.data(), 0, nullptr)) return {};
  img.w = static_cast<int>(pi.width);
  img.h = static_cast<int>(pi.height);
  return img;
}

}  // namespace tensorcal::testing
