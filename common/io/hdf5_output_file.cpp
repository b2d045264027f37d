#include "common/io/hdf5_output_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <utility>

#include "common/core/errors.h"

namespace filmcolor {
namespace {

// What one output file's writes came to, shared by the driver and the
// Hdf5OutputFile that owns it.
struct WriteState {
  std::string first_failure;  // "" while every write succeeded
  bool closing = false;       // failures from now on are only recorded
};

// The driver's information on a file access property list.
struct DriverInfo {
  WriteState* state;
};

// One open file of the driver; `pub` first, as HDF5 requires.
struct DriverFile {
  H5FD_t pub;
  int fd;
  haddr_t eoa, eof;
  dev_t device;
  ino_t inode;
  WriteState* state;
};

std::atomic<std::uint64_t> g_writes{0};
std::atomic<std::uint64_t> g_fail_write_number{0};

DriverFile* AsFile(H5FD_t* f) { return reinterpret_cast<DriverFile*>(f); }
const DriverFile* AsFile(const H5FD_t* f) { return reinterpret_cast<const DriverFile*>(f); }

herr_t PushError(hid_t minor, const std::string& what) {
  H5Epush2(H5E_DEFAULT, __FILE__, "filmcolor output driver", __LINE__, H5E_ERR_CLS, H5E_VFL, minor, "%s",
           what.c_str());
  return -1;
}

// Records a failed write or truncation: the file is lost from now on.  The
// first one is reported to HDF5 (so the writer stops), unless the file is
// being closed, when a failure must not stop HDF5 from releasing it.
herr_t Failure(DriverFile* f, const std::string& what) {
  const bool first = f->state->first_failure.empty();
  if (first) f->state->first_failure = what;
  if (!first || f->state->closing) return 0;
  return PushError(H5E_WRITEERROR, what);
}
bool Lost(const DriverFile* f) { return !f->state->first_failure.empty(); }

void* InfoCopy(const void* info) {
  auto* copy = static_cast<DriverInfo*>(std::malloc(sizeof(DriverInfo)));
  if (copy != nullptr) std::memcpy(copy, info, sizeof(DriverInfo));
  return copy;
}
herr_t InfoFree(void* info) {
  std::free(info);
  return 0;
}

H5FD_t* Open(const char* name, unsigned flags, hid_t fapl, haddr_t maxaddr) {
  const auto* info = static_cast<const DriverInfo*>(H5Pget_driver_info(fapl));
  if (info == nullptr || info->state == nullptr || maxaddr == 0 || maxaddr == HADDR_UNDEF) {
    PushError(H5E_BADVALUE, "the output driver needs its file access list");
    return nullptr;
  }
  int os_flags = (flags & H5F_ACC_RDWR) ? O_RDWR : O_RDONLY;
  if (flags & H5F_ACC_TRUNC) os_flags |= O_TRUNC;
  if (flags & H5F_ACC_CREAT) os_flags |= O_CREAT;
  if (flags & H5F_ACC_EXCL) os_flags |= O_EXCL;
  const int fd = ::open(name, os_flags | O_CLOEXEC, 0666);
  if (fd < 0) {
    PushError(H5E_CANTOPENFILE, std::strerror(errno));
    return nullptr;
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    PushError(H5E_CANTOPENFILE, std::strerror(errno));
    ::close(fd);
    return nullptr;
  }
  auto* f = static_cast<DriverFile*>(std::calloc(1, sizeof(DriverFile)));
  if (f == nullptr) {
    ::close(fd);
    PushError(H5E_CANTALLOC, "out of memory");
    return nullptr;
  }
  f->fd = fd;
  f->eoa = 0;
  f->eof = static_cast<haddr_t>(st.st_size);
  f->device = st.st_dev;
  f->inode = st.st_ino;
  f->state = info->state;
  return &f->pub;
}

herr_t Close(H5FD_t* file) {
  DriverFile* f = AsFile(file);
  const bool closed = ::close(f->fd) == 0;
  const int close_errno = errno;
  // Always released: a failure is recorded for the owner, never kept by HDF5.
  if (!closed) {
    const bool closing = f->state->closing;
    f->state->closing = true;
    Failure(f, std::string("closing the file: ") + std::strerror(close_errno));
    f->state->closing = closing;
  }
  std::free(f);
  return 0;
}

int Compare(const H5FD_t* a, const H5FD_t* b) {
  const DriverFile *fa = AsFile(a), *fb = AsFile(b);
  if (fa->device != fb->device) return fa->device < fb->device ? -1 : 1;
  if (fa->inode != fb->inode) return fa->inode < fb->inode ? -1 : 1;
  return 0;
}

herr_t Query(const H5FD_t*, unsigned long* flags) {
  if (flags != nullptr)
    *flags = H5FD_FEAT_AGGREGATE_METADATA | H5FD_FEAT_ACCUMULATE_METADATA | H5FD_FEAT_DATA_SIEVE |
             H5FD_FEAT_AGGREGATE_SMALLDATA;
  return 0;
}

haddr_t GetEoa(const H5FD_t* file, H5FD_mem_t) { return AsFile(file)->eoa; }
herr_t SetEoa(H5FD_t* file, H5FD_mem_t, haddr_t addr) {
  AsFile(file)->eoa = addr;
  return 0;
}
haddr_t GetEof(const H5FD_t* file, H5FD_mem_t) { return AsFile(file)->eof; }

herr_t GetHandle(H5FD_t* file, hid_t, void** handle) {
  if (handle == nullptr) return PushError(H5E_BADVALUE, "no handle pointer");
  *handle = &AsFile(file)->fd;
  return 0;
}

herr_t Read(H5FD_t* file, H5FD_mem_t, hid_t, haddr_t addr, size_t size, void* buffer) {
  DriverFile* f = AsFile(file);
  auto* out = static_cast<unsigned char*>(buffer);
  while (size > 0) {
    const ssize_t n = ::pread(f->fd, out, size, static_cast<off_t>(addr));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return PushError(H5E_READERROR, std::strerror(errno));
    if (n == 0) {  // past the end of the file (or of what a lost file kept): zeros
      std::memset(out, 0, size);
      break;
    }
    out += n;
    addr += static_cast<haddr_t>(n);
    size -= static_cast<size_t>(n);
  }
  return 0;
}

herr_t Write(H5FD_t* file, H5FD_mem_t, hid_t, haddr_t addr, size_t size, const void* buffer) {
  DriverFile* f = AsFile(file);
  if (Lost(f)) return 0;  // the file will be removed: discard
  const std::uint64_t number = g_writes.fetch_add(1) + 1;
  if (number == g_fail_write_number.load()) return Failure(f, std::strerror(ENOSPC));
  const auto* in = static_cast<const unsigned char*>(buffer);
  haddr_t at = addr;
  size_t left = size;
  while (left > 0) {
    const ssize_t n = ::pwrite(f->fd, in, left, static_cast<off_t>(at));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return Failure(f, std::strerror(n < 0 ? errno : EIO));
    in += n;
    at += static_cast<haddr_t>(n);
    left -= static_cast<size_t>(n);
  }
  if (at > f->eof) f->eof = at;
  return 0;
}

herr_t Truncate(H5FD_t* file, hid_t, hbool_t) {
  DriverFile* f = AsFile(file);
  if (Lost(f) || f->eoa == f->eof) return 0;
  if (::ftruncate(f->fd, static_cast<off_t>(f->eoa)) != 0) return Failure(f, std::strerror(errno));
  f->eof = f->eoa;
  return 0;
}

herr_t Lock(H5FD_t*, hbool_t) { return 0; }  // a temporary file of this process alone
herr_t Unlock(H5FD_t*) { return 0; }

H5FD_class_t MakeDriverClass() {
  H5FD_class_t c;
  std::memset(&c, 0, sizeof c);
  c.name = "filmcolor_output";
  c.maxaddr = static_cast<haddr_t>(INT64_MAX);
  c.fc_degree = H5F_CLOSE_STRONG;
  c.fapl_size = sizeof(DriverInfo);
  c.fapl_copy = InfoCopy;
  c.fapl_free = InfoFree;
  c.open = Open;
  c.close = Close;
  c.cmp = Compare;
  c.query = Query;
  c.get_eoa = GetEoa;
  c.set_eoa = SetEoa;
  c.get_eof = GetEof;
  c.get_handle = GetHandle;
  c.read = Read;
  c.write = Write;
  c.truncate = Truncate;
  c.lock = Lock;
  c.unlock = Unlock;
  for (H5FD_mem_t& m : c.fl_map) m = H5FD_MEM_DEFAULT;
  return c;
}

// The driver's ID, registered once per library life (H5close at exit frees it).
hid_t DriverId() {
  static const H5FD_class_t driver_class = MakeDriverClass();
  static hid_t id = H5I_INVALID_HID;
  if (id < 0 || H5Iis_valid(id) <= 0) id = H5FDregister(&driver_class);
  return id;
}

}  // namespace

struct Hdf5OutputFile::State : WriteState {};

Hdf5OutputFile::Hdf5OutputFile(const std::string& temp_path, std::string where)
    : where_(std::move(where)), state_(std::make_unique<State>()) {
  const auto fail = [&] {
    const std::string detail = TakeHdf5ErrorDetail();
    throw InputError(where_ + ": cannot create the file" + (detail.empty() ? "" : " (" + detail + ")"));
  };
  const hid_t driver = DriverId();
  const H5Id fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  const DriverInfo info{state_.get()};
  if (driver < 0 || !fapl.valid() || H5Pset_driver(fapl.get(), driver, &info) < 0 ||
      H5Pset_fclose_degree(fapl.get(), H5F_CLOSE_STRONG) < 0)
    fail();
  file_ = H5Id(H5Fcreate(temp_path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()), H5Fclose);
  if (!file_.valid()) fail();
}

Hdf5OutputFile::~Hdf5OutputFile() {
  state_->closing = true;
  file_.Close();
}

void Hdf5OutputFile::Close() {
  FILMCOLOR_CHECK(file_.valid());
  const bool flushed = H5Fflush(file_.get(), H5F_SCOPE_LOCAL) >= 0;
  std::string detail = TakeHdf5ErrorDetail();
  state_->closing = true;  // from here on HDF5 must be able to let go of the file
  const bool closed = file_.Close() >= 0;
  if (detail.empty()) detail = TakeHdf5ErrorDetail();
  if (flushed && closed && state_->first_failure.empty()) return;
  if (!state_->first_failure.empty()) detail = state_->first_failure;
  throw InputError(where_ + ": cannot write the file" + (detail.empty() ? "" : " (" + detail + ")"));
}

namespace hdf5_write_faults {
void FailWriteNumber(std::uint64_t n) {
  g_writes.store(0);
  g_fail_write_number.store(n);
}
std::uint64_t WritesSoFar() { return g_writes.load(); }
}  // namespace hdf5_write_faults

}  // namespace filmcolor
