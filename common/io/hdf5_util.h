// Small HDF5 C-API helpers shared by the table and result files: RAII handles,
// silencing HDF5's own error printing, and its innermost error message.
// Include only from .cpp files that link HDF5 (filmcolor_hdf5).
#pragma once

#include <hdf5.h>

#include <algorithm>
#include <string>

namespace filmcolor {

// Turns HDF5's automatic error-stack printing off for the lifetime of the
// object and restores the previous handler afterwards.
class Hdf5ErrorSilencer {
 public:
  Hdf5ErrorSilencer() {
    H5Eget_auto2(H5E_DEFAULT, &old_func_, &old_data_);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~Hdf5ErrorSilencer() { H5Eset_auto2(H5E_DEFAULT, old_func_, old_data_); }
  Hdf5ErrorSilencer(const Hdf5ErrorSilencer&) = delete;
  Hdf5ErrorSilencer& operator=(const Hdf5ErrorSilencer&) = delete;

 private:
  H5E_auto2_t old_func_ = nullptr;
  void* old_data_ = nullptr;
};

inline herr_t CaptureInnermostError(unsigned n, const H5E_error2_t* err, void* client) {
  // Walking upward, entry 0 is where the error was first detected.
  if (n == 0 && err != nullptr && err->desc != nullptr)
    *static_cast<std::string*>(client) = err->desc;
  return 0;
}

// The innermost message on HDF5's error stack, on one line ("" if none); clears the stack.
inline std::string TakeHdf5ErrorDetail() {
  std::string desc;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, CaptureInnermostError, &desc);
  H5Eclear2(H5E_DEFAULT);
  std::replace(desc.begin(), desc.end(), '\n', ' ');
  return desc;
}

// Owns one hid_t and closes it with the matching H5*close.
class H5Id {
 public:
  using Closer = herr_t (*)(hid_t);
  H5Id() = default;
  H5Id(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  H5Id(H5Id&& o) noexcept : id_(o.id_), closer_(o.closer_) { o.id_ = H5I_INVALID_HID; }
  H5Id& operator=(H5Id&& o) noexcept {
    if (this != &o) {
      Close();
      id_ = o.id_;
      closer_ = o.closer_;
      o.id_ = H5I_INVALID_HID;
    }
    return *this;
  }
  H5Id(const H5Id&) = delete;
  H5Id& operator=(const H5Id&) = delete;
  ~H5Id() { Close(); }

  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  // Closes now; returns the closer's status (negative on failure).
  herr_t Close() noexcept {
    herr_t status = 0;
    if (id_ >= 0 && closer_ != nullptr) status = closer_(id_);
    id_ = H5I_INVALID_HID;
    return status;
  }

 private:
  hid_t id_ = H5I_INVALID_HID;
  Closer closer_ = nullptr;
};

}  // namespace filmcolor
