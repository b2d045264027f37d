#include "common/io/hdf5_chunks.h"

#include <libdeflate.h>
#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <memory>

namespace filmcolor {
namespace {

using FailFn = std::function<void(const std::string&)>;

// Raw chunk bytes kept in memory at once (compressed or not) per batch.
constexpr std::size_t kBatchBytes = std::size_t{64} << 20;

std::string Coordinates(const std::vector<hsize_t>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + std::to_string(v[i]);
  return s + "]";
}

std::size_t Product(const std::vector<hsize_t>& v) {
  std::size_t n = 1;
  for (hsize_t d : v) n *= static_cast<std::size_t>(d);
  return n;
}

// The chunk grid: chunk origins (element coordinates) of every chunk that
// meets the box [start, start + count), row-major.
std::vector<std::vector<hsize_t>> ChunkOrigins(const std::vector<hsize_t>& start, const std::vector<hsize_t>& count,
                                               const std::vector<hsize_t>& chunk) {
  const std::size_t rank = chunk.size();
  std::vector<hsize_t> first(rank), last(rank);
  for (std::size_t d = 0; d < rank; ++d) {
    if (count[d] == 0) return {};
    first[d] = start[d] / chunk[d];
    last[d] = (start[d] + count[d] - 1) / chunk[d];
  }
  std::vector<std::vector<hsize_t>> origins;
  std::vector<hsize_t> c = first;
  while (true) {
    std::vector<hsize_t> o(rank);
    for (std::size_t d = 0; d < rank; ++d) o[d] = c[d] * chunk[d];
    origins.push_back(std::move(o));
    bool done = true;  // odometer over the chunk grid, last dimension fastest
    for (std::size_t d = rank; d-- > 0;) {
      if (++c[d] <= last[d]) {
        done = false;
        break;
      }
      c[d] = first[d];
    }
    if (done) return origins;
  }
}

// Copies the intersection of a chunk (origin, shape `chunk`, buffer `chunk_buf`)
// and a box (origin `box_start`, shape `box_count`, buffer `box_buf`), both
// row-major, in the direction given: to_chunk = box → chunk, else chunk → box.
void CopyIntersection(const std::vector<hsize_t>& origin, const std::vector<hsize_t>& chunk, std::uint8_t* chunk_buf,
                      const std::vector<hsize_t>& box_start, const std::vector<hsize_t>& box_count,
                      std::uint8_t* box_buf, std::size_t element_size, bool to_chunk) {
  const std::size_t rank = chunk.size();
  std::vector<hsize_t> lo(rank), hi(rank);
  for (std::size_t d = 0; d < rank; ++d) {
    lo[d] = std::max(origin[d], box_start[d]);
    hi[d] = std::min(origin[d] + chunk[d], box_start[d] + box_count[d]);
    if (lo[d] >= hi[d]) return;
  }
  const std::size_t run = static_cast<std::size_t>(hi[rank - 1] - lo[rank - 1]) * element_size;
  std::vector<hsize_t> p = lo;  // the first element of the current run
  while (true) {
    std::size_t ci = 0, bi = 0;
    for (std::size_t d = 0; d < rank; ++d) {
      ci = ci * chunk[d] + (p[d] - origin[d]);
      bi = bi * box_count[d] + (p[d] - box_start[d]);
    }
    std::uint8_t* c = chunk_buf + ci * element_size;
    std::uint8_t* b = box_buf + bi * element_size;
    if (to_chunk)
      std::memcpy(c, b, run);
    else
      std::memcpy(b, c, run);
    bool done = true;  // odometer over every dimension but the last (the run)
    for (std::size_t d = rank - 1; d-- > 0;) {
      if (++p[d] < hi[d]) {
        done = false;
        break;
      }
      p[d] = lo[d];
    }
    if (done) return;
  }
}

// HDF5's shuffle filter (H5Zshuffle.c): byte j of element i goes to
// position j·n + i; n = bytes / element_size (chunks hold whole elements).
void Shuffle(const std::uint8_t* in, std::uint8_t* out, std::size_t bytes, std::size_t element_size) {
  const std::size_t n = bytes / element_size;
  for (std::size_t j = 0; j < element_size; ++j)
    for (std::size_t i = 0; i < n; ++i) out[j * n + i] = in[i * element_size + j];
}
void Unshuffle(const std::uint8_t* in, std::uint8_t* out, std::size_t bytes, std::size_t element_size) {
  const std::size_t n = bytes / element_size;
  for (std::size_t j = 0; j < element_size; ++j)
    for (std::size_t i = 0; i < n; ++i) out[i * element_size + j] = in[j * n + i];
}

struct CompressorDeleter {
  void operator()(libdeflate_compressor* c) const { libdeflate_free_compressor(c); }
};
struct DecompressorDeleter {
  void operator()(libdeflate_decompressor* d) const { libdeflate_free_decompressor(d); }
};

// The dataset's filters as (shuffle, deflate) positions in its pipeline;
// false if it has any other filter or is not chunked.
struct Pipeline {
  int shuffle = -1, deflate = -1;  // filter index, -1 = absent
  std::vector<hsize_t> chunk;
};
// The stored bytes of the chunk at `origin` as its index records them, which
// is what H5Dread_chunk reads (0: not allocated); false if the index cannot be
// read.  Not H5Dget_chunk_storage_size: for a dataset without filters HDF5
// 1.10.8 reports the chunk's nominal size there, whatever the index says, so
// a buffer of that size overflowed when the index claimed more (found by
// fuzz_height_map; tests/fuzz/regressions/height_map_unfiltered_chunk_claims_49_bytes).
bool StoredChunkBytes(hid_t dataset, const hsize_t* origin, hsize_t* bytes) {
  unsigned filter_mask = 0;
  haddr_t address = HADDR_UNDEF;
  *bytes = 0;
  if (H5Dget_chunk_info_by_coord(dataset, origin, &filter_mask, &address, bytes) < 0) return false;
  if (address == HADDR_UNDEF) *bytes = 0;
  return true;
}

bool ReadPipeline(hid_t dataset, Pipeline& p) {
  const H5Id dcpl(H5Dget_create_plist(dataset), H5Pclose);
  if (!dcpl.valid() || H5Pget_layout(dcpl.get()) != H5D_CHUNKED) return false;
  const int rank = H5Pget_chunk(dcpl.get(), 0, nullptr);
  if (rank <= 0) return false;
  p.chunk.assign(static_cast<std::size_t>(rank), 0);
  if (H5Pget_chunk(dcpl.get(), rank, p.chunk.data()) != rank) return false;
  const int n = H5Pget_nfilters(dcpl.get());
  if (n < 0) return false;
  for (int i = 0; i < n; ++i) {
    unsigned flags = 0, cd[8];
    std::size_t ncd = 8;
    const H5Z_filter_t id = H5Pget_filter2(dcpl.get(), static_cast<unsigned>(i), &flags, &ncd, cd, 0, nullptr, nullptr);
    if (id == H5Z_FILTER_SHUFFLE && p.shuffle < 0 && p.deflate < 0)
      p.shuffle = i;
    else if (id == H5Z_FILTER_DEFLATE && p.deflate < 0)
      p.deflate = i;
    else
      return false;
  }
  return true;
}

bool SameType(hid_t dataset, hid_t mem_type) {
  const H5Id file_type(H5Dget_type(dataset), H5Tclose);
  return file_type.valid() && H5Tequal(file_type.get(), mem_type) > 0;
}

}  // namespace

H5Id ChunkedDatasetProperties(const std::vector<hsize_t>& chunk, const ChunkFilters& filters, const FailFn& fail) {
  H5Id dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  if (!dcpl.valid() || H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data()) < 0 ||
      H5Pset_fill_time(dcpl.get(), H5D_FILL_TIME_NEVER) < 0 || H5Pset_obj_track_times(dcpl.get(), false) < 0)
    fail("the chunk layout");
  if (filters.deflate_level > 0) {
    if (filters.shuffle && H5Pset_shuffle(dcpl.get()) < 0) fail("the shuffle filter");
    if (H5Pset_deflate(dcpl.get(), static_cast<unsigned>(std::min(filters.deflate_level, 9))) < 0)
      fail("the deflate filter");
  }
  return dcpl;
}

void WriteChunksParallel(hid_t dataset, hid_t mem_type, const std::vector<hsize_t>& dims,
                         const std::vector<hsize_t>& chunk, const void* data, const ChunkFilters& filters,
                         const FailFn& fail) {
  if (Product(dims) == 0) return;
  const std::size_t element_size = H5Tget_size(mem_type);
  if (filters.deflate_level <= 0 || !SameType(dataset, mem_type)) {
    if (H5Dwrite(dataset, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0) fail("the data");
    return;
  }
  const bool shuffle = filters.shuffle && element_size > 1;
  const std::uint32_t raw_mask = filters.shuffle ? 0x3u : 0x1u;  // every filter of the pipeline skipped
  const std::vector<hsize_t> zero(dims.size(), 0);
  const std::vector<std::vector<hsize_t>> origins = ChunkOrigins(zero, dims, chunk);
  const std::size_t chunk_bytes = Product(chunk) * element_size;
  const std::size_t batch = std::max<std::size_t>(1, kBatchBytes / chunk_bytes);
  auto* source = static_cast<std::uint8_t*>(const_cast<void*>(data));  // read only (to_chunk copies)
  std::vector<std::vector<std::uint8_t>> stored(std::min(batch, origins.size()));
  std::vector<std::uint32_t> masks(stored.size());
  for (std::size_t first = 0; first < origins.size(); first += batch) {
    const std::size_t n = std::min(batch, origins.size() - first);
#pragma omp parallel
    {
      const std::unique_ptr<libdeflate_compressor, CompressorDeleter> z(
          libdeflate_alloc_compressor(std::min(filters.deflate_level, 12)));
      std::vector<std::uint8_t> plain(chunk_bytes), shuffled(shuffle ? chunk_bytes : 0);
#pragma omp for schedule(dynamic)
      for (std::size_t i = 0; i < n; ++i) {
        std::fill(plain.begin(), plain.end(), std::uint8_t{0});
        CopyIntersection(origins[first + i], chunk, plain.data(), zero, dims, source, element_size, true);
        const std::uint8_t* in = plain.data();
        if (shuffle) {
          Shuffle(plain.data(), shuffled.data(), chunk_bytes, element_size);
          in = shuffled.data();
        }
        std::vector<std::uint8_t>& out = stored[i];
        out.resize(z ? libdeflate_zlib_compress_bound(z.get(), chunk_bytes) : 0);
        const std::size_t packed = z ? libdeflate_zlib_compress(z.get(), in, chunk_bytes, out.data(), out.size()) : 0;
        if (packed > 0 && packed < chunk_bytes) {
          out.resize(packed);
          masks[i] = 0;
        } else {  // incompressible (or no compressor): stored raw, every filter skipped
          out.assign(plain.begin(), plain.end());
          masks[i] = raw_mask;
        }
      }
    }
    for (std::size_t i = 0; i < n; ++i)
      if (H5Dwrite_chunk(dataset, H5P_DEFAULT, masks[i], origins[first + i].data(), stored[i].size(),
                         stored[i].data()) < 0)
        fail("the chunk at " + Coordinates(origins[first + i]));
  }
}

bool ReadBoxParallel(hid_t dataset, hid_t mem_type, const std::vector<hsize_t>& start,
                     const std::vector<hsize_t>& count, void* out, const FailFn& fail) {
  Pipeline p;
  if (!ReadPipeline(dataset, p) || p.chunk.size() != start.size() || !SameType(dataset, mem_type)) return false;
  {
    const H5Id space(H5Dget_space(dataset), H5Sclose);
    std::vector<hsize_t> dims(start.size());
    if (!space.valid() || H5Sget_simple_extent_ndims(space.get()) != static_cast<int>(dims.size()) ||
        H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr) < 0)
      return false;
    for (std::size_t d = 0; d < dims.size(); ++d)
      if (count[d] > dims[d] || start[d] > dims[d] - count[d]) return false;
  }
  const std::size_t element_size = H5Tget_size(mem_type);
  const std::vector<std::vector<hsize_t>> origins = ChunkOrigins(start, count, p.chunk);
  std::size_t chunk_bytes = element_size;  // the chunk shape comes from the file: checked
  for (hsize_t c : p.chunk)
    if (__builtin_mul_overflow(chunk_bytes, static_cast<std::size_t>(c), &chunk_bytes))
      fail("its chunk shape " + Coordinates(p.chunk) + " holds more bytes than any memory");
  hsize_t file_bytes = 0;  // the chunk index's sizes come from the file: each must fit in it
  {
    const H5Id file(H5Iget_file_id(dataset), H5Fclose);
    if (!file.valid() || H5Fget_filesize(file.get(), &file_bytes) < 0) return false;
  }
  std::vector<hsize_t> stored_bytes(origins.size());
  for (std::size_t i = 0; i < origins.size(); ++i) {
    if (!StoredChunkBytes(dataset, origins[i].data(), &stored_bytes[i]) || stored_bytes[i] == 0)
      return false;  // unallocated (fill value) or unreadable: HDF5's own path decides
    if (stored_bytes[i] > file_bytes)
      fail("the chunk at " + Coordinates(origins[i]) + " claims " + std::to_string(stored_bytes[i]) +
           " stored bytes, more than the file's " + std::to_string(file_bytes));
    // Before any chunk-sized buffer: a chunk stored raw or deflated decodes to
    // at most deflate's largest ratio (about 1032:1) of its stored bytes.
    if (chunk_bytes / kMaxDeflateRatio > stored_bytes[i])
      fail("the chunk at " + Coordinates(origins[i]) + " stores " + std::to_string(stored_bytes[i]) +
           " bytes, which cannot decode to its " + std::to_string(chunk_bytes) + " bytes");
  }
  const std::size_t batch = std::max<std::size_t>(1, kBatchBytes / std::max<std::size_t>(1, chunk_bytes));
  std::vector<std::vector<std::uint8_t>> raw(std::min(batch, origins.size()));
  std::vector<std::uint32_t> masks(raw.size());
  auto* box = static_cast<std::uint8_t*>(out);
  for (std::size_t first = 0; first < origins.size(); first += batch) {
    const std::size_t n = std::min(batch, origins.size() - first);
    for (std::size_t i = 0; i < n; ++i) {
      raw[i].resize(static_cast<std::size_t>(stored_bytes[first + i]));
      if (H5Dread_chunk(dataset, H5P_DEFAULT, origins[first + i].data(), &masks[i], raw[i].data()) < 0) return false;
    }
    // The first bad chunk in order, whichever thread meets it first, so that
    // the message does not depend on the schedule.
    std::string error;
    std::size_t error_at = n;
#pragma omp parallel
    {
      const std::unique_ptr<libdeflate_decompressor, DecompressorDeleter> z(libdeflate_alloc_decompressor());
      std::vector<std::uint8_t> plain(chunk_bytes), unshuffled(chunk_bytes);
#pragma omp for schedule(dynamic)
      for (std::size_t i = 0; i < n; ++i) {
        const bool deflated = p.deflate >= 0 && !(masks[i] >> p.deflate & 1u);
        const bool shuffled = p.shuffle >= 0 && !(masks[i] >> p.shuffle & 1u) && element_size > 1;
        std::size_t actual = raw[i].size();
        bool ok = true;
        if (deflated)
          ok = z && libdeflate_zlib_decompress(z.get(), raw[i].data(), raw[i].size(), plain.data(), chunk_bytes,
                                               &actual) == LIBDEFLATE_SUCCESS;
        else if (actual == chunk_bytes)
          std::memcpy(plain.data(), raw[i].data(), chunk_bytes);
        if (!ok || actual != chunk_bytes) {
#pragma omp critical(filmcolor_chunk_error)
          if (i < error_at) {
            error_at = i;
            error = "the chunk at " + Coordinates(origins[first + i]) + " decodes to " +
                    (ok ? std::to_string(actual) + " bytes" : std::string("more bytes or invalid deflate data")) +
                    ", expected " + std::to_string(chunk_bytes) + " bytes";
          }
          continue;
        }
        std::uint8_t* chunk_data = plain.data();
        if (shuffled) {
          Unshuffle(plain.data(), unshuffled.data(), chunk_bytes, element_size);
          chunk_data = unshuffled.data();
        }
        CopyIntersection(origins[first + i], p.chunk, chunk_data, start, count, box, element_size, false);
      }
    }
    if (!error.empty()) fail(error);
  }
  return true;
}

namespace {

// The name of a filter in messages: HDF5's own for the filters it ships,
// otherwise the name the file gives (printable ASCII only) and its id.
std::string FilterText(H5Z_filter_t id, const char* name_in_file) {
  switch (id) {
    case H5Z_FILTER_DEFLATE: return "deflate (id 1)";
    case H5Z_FILTER_SHUFFLE: return "shuffle (id 2)";
    case H5Z_FILTER_FLETCHER32: return "fletcher32 (id 3)";
    case H5Z_FILTER_SZIP: return "szip (id 4)";
    case H5Z_FILTER_NBIT: return "nbit (id 5)";
    case H5Z_FILTER_SCALEOFFSET: return "scaleoffset (id 6)";
    default: break;
  }
  std::string name;
  for (const char* c = name_in_file; *c != '\0' && name.size() < 40; ++c)
    if (*c >= 0x20 && *c < 0x7f) name += *c;
  return (name.empty() ? std::string("unnamed") : "'" + name + "'") + " (id " + std::to_string(id) + ")";
}

// Refuses a chunked dataset's pipeline unless it is at most shuffle, then deflate.
void RequireShuffleDeflatePipeline(hid_t dcpl, const FailFn& fail) {
  const int n = H5Pget_nfilters(dcpl);
  if (n < 0) fail("cannot read its filters");
  bool shuffle = false, deflate = false;
  for (int i = 0; i < n; ++i) {
    unsigned flags = 0, filter_config = 0, cd[8];
    std::size_t ncd = 8;
    char name[64] = "";
    const H5Z_filter_t id =
        H5Pget_filter2(dcpl, static_cast<unsigned>(i), &flags, &ncd, cd, sizeof name, name, &filter_config);
    name[sizeof name - 1] = '\0';
    if (id == H5Z_FILTER_SHUFFLE && !shuffle && !deflate)
      shuffle = true;
    else if (id == H5Z_FILTER_DEFLATE && !deflate)
      deflate = true;
    else
      fail("uses filter " + (id < 0 ? std::string("(unreadable)") : FilterText(id, name)) +
           (id == H5Z_FILTER_SHUFFLE && deflate                          ? " after deflate"
            : id == H5Z_FILTER_SHUFFLE || id == H5Z_FILTER_DEFLATE ? " twice"
                                                                     : "") +
           "; expected deflate and shuffle");
  }
}

std::uint64_t FileBytes(hid_t dataset, const FailFn& fail) {
  const H5Id file(H5Iget_file_id(dataset), H5Fclose);
  hsize_t bytes = 0;
  if (!file.valid() || H5Fget_filesize(file.get(), &bytes) < 0) fail("cannot read the file's size");
  return bytes;
}

std::vector<hsize_t> Dims(hid_t dataset, std::size_t rank, const FailFn& fail) {
  const H5Id space(H5Dget_space(dataset), H5Sclose);
  std::vector<hsize_t> dims(rank);
  if (!space.valid() || H5Sget_simple_extent_ndims(space.get()) != static_cast<int>(rank) ||
      H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr) < 0)
    fail("cannot read its shape, or it is not of rank " + std::to_string(rank));
  return dims;
}

// Product of `dims` times `element_size`, refused past 2^64.
std::uint64_t CheckedBytes(const std::vector<hsize_t>& dims, std::uint64_t element_size, const std::string& what,
                           const FailFn& fail) {
  std::uint64_t bytes = element_size;
  for (hsize_t d : dims)
    if (__builtin_mul_overflow(bytes, static_cast<std::uint64_t>(d), &bytes))
      fail(what + " " + Coordinates(dims) + " holds more bytes than any memory");
  return bytes;
}

}  // namespace

CheckedRead PlanCheckedRead(hid_t dataset, hid_t mem_type, const std::vector<hsize_t>& start,
                            const std::vector<hsize_t>& count, const FailFn& fail) {
  const H5Id file_type(H5Dget_type(dataset), H5Tclose);
  if (!file_type.valid()) fail("cannot read its type");
  const H5T_class_t type_class = H5Tget_class(file_type.get());
  const std::size_t file_size = H5Tget_size(file_type.get()), mem_size = H5Tget_size(mem_type);
  if ((type_class != H5T_INTEGER && type_class != H5T_FLOAT) || file_size == 0 || file_size > 8)
    fail("has elements of " + std::to_string(file_size) +
         " bytes of a non-numeric or unusual type; expected integers or floats of 1 to 8 bytes");
  const std::vector<hsize_t> dims = Dims(dataset, count.size(), fail);
  for (std::size_t d = 0; d < dims.size(); ++d)
    if (count[d] > dims[d] || start[d] > dims[d] - count[d])
      fail("has shape " + Coordinates(dims) + ", too small for the box from " + Coordinates(start) + " of " +
           Coordinates(count));
  CheckedRead plan;
  plan.box_bytes = CheckedBytes(count, mem_size, "the box", fail);
  const std::uint64_t box_file_bytes = CheckedBytes(count, file_size, "the box", fail);
  const std::uint64_t dataset_bytes = CheckedBytes(dims, file_size, "its shape", fail);
  const std::uint64_t file_bytes = FileBytes(dataset, fail);
  const H5Id dcpl(H5Dget_create_plist(dataset), H5Pclose);
  if (!dcpl.valid()) fail("cannot read its layout");
  const H5D_layout_t layout = H5Pget_layout(dcpl.get());
  if (layout == H5D_COMPACT || layout == H5D_CONTIGUOUS) {
    // No filter applies to these layouts: the bytes are stored as they are.
    if (dataset_bytes == 0) return plan;
    const hsize_t stored = H5Dget_storage_size(dataset);
    const haddr_t offset = layout == H5D_CONTIGUOUS ? H5Dget_offset(dataset) : 0;
    if (layout == H5D_CONTIGUOUS && offset == HADDR_UNDEF)
      fail("has shape " + Coordinates(dims) +
           " but no data stored in the file (unwritten, or in an external file); it would read as the fill value");
    if (stored < dataset_bytes || dataset_bytes > file_bytes ||
        (layout == H5D_CONTIGUOUS && offset > file_bytes - dataset_bytes))
      fail("claims " + std::to_string(dataset_bytes) + " bytes of data (shape " + Coordinates(dims) + "), but " +
           (stored < dataset_bytes ? std::to_string(stored) + " are stored"
                                   : "they do not lie inside the file's " + std::to_string(file_bytes) + " bytes") +
           " (truncated or corrupt)");
    return plan;
  }
  if (layout != H5D_CHUNKED)
    fail("has a layout (virtual or unknown) that cannot be read; expected chunked, contiguous or compact");
  RequireShuffleDeflatePipeline(dcpl.get(), fail);
  const ChunkCount chunks = CountChunks(dataset, fail);
  if (!chunks.complete())
    fail("has " + std::to_string(chunks.stored) + " of " + std::to_string(chunks.needed) +
         " chunks written; the rest would read as the fill value");
  if (box_file_bytes / kMaxDeflateRatio > file_bytes)
    fail("claims " + std::to_string(box_file_bytes) + " bytes of data (box " + Coordinates(count) +
         "), more than its " + std::to_string(file_bytes) + "-byte file can hold");
  std::vector<hsize_t> chunk(dims.size());
  if (H5Pget_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data()) != static_cast<int>(chunk.size()))
    fail("cannot read its chunk shape");
  for (hsize_t c : chunk)
    if (c == 0) fail("has a chunk dimension of 0");
  const std::uint64_t chunk_bytes = CheckedBytes(chunk, file_size, "its chunk shape", fail);
  // Every chunk the box touches, odometer over the chunk grid (nothing stored per chunk).
  std::uint64_t touched = 0, largest_stored = 0;
  if (plan.box_bytes > 0) {
    const std::size_t rank = chunk.size();
    std::vector<hsize_t> first(rank), last(rank), c(rank), origin(rank);
    for (std::size_t d = 0; d < rank; ++d) {
      first[d] = start[d] / chunk[d];
      last[d] = (start[d] + count[d] - 1) / chunk[d];
    }
    c = first;
    for (bool done = false; !done;) {
      for (std::size_t d = 0; d < rank; ++d) origin[d] = c[d] * chunk[d];
      hsize_t stored = 0;
      if (!StoredChunkBytes(dataset, origin.data(), &stored))
        fail("cannot read the chunk index at " + Coordinates(origin));
      if (stored == 0) fail("the chunk at " + Coordinates(origin) + " is not written; it would read as the fill value");
      if (stored > file_bytes)
        fail("the chunk at " + Coordinates(origin) + " claims " + std::to_string(stored) +
             " stored bytes, more than the file's " + std::to_string(file_bytes));
      if (chunk_bytes / kMaxDeflateRatio > stored)
        fail("the chunk at " + Coordinates(origin) + " stores " + std::to_string(stored) +
             " bytes, which cannot decode to its " + std::to_string(chunk_bytes) + " bytes");
      largest_stored = std::max<std::uint64_t>(largest_stored, stored);
      ++touched;
      done = true;
      for (std::size_t d = rank; d-- > 0;) {
        if (++c[d] <= last[d]) {
          done = false;
          break;
        }
        c[d] = first[d];
      }
    }
  }
  // ReadBoxParallel: two chunk buffers per thread, one batch of stored
  // chunks, the chunk origins and sizes; a conversion copy of the box when
  // the file's type is not the memory type.
  const std::uint64_t batch = std::min<std::uint64_t>(
      touched, std::max<std::uint64_t>(1, kBatchBytes / std::max<std::uint64_t>(1, chunk_bytes)));
  const auto threads = static_cast<std::uint64_t>(omp_get_max_threads());
  const std::uint64_t per_chunk_entry =
      sizeof(std::vector<hsize_t>) + 16 + sizeof(hsize_t) * chunk.size() + sizeof(hsize_t) + sizeof(std::uint32_t);
  std::uint64_t working = SaturatingMul(SaturatingMul(2, chunk_bytes), threads);
  working = SaturatingAdd(working, SaturatingMul(batch, largest_stored));
  working = SaturatingAdd(working, SaturatingMul(touched, per_chunk_entry));
  if (H5Tequal(file_type.get(), mem_type) <= 0 && file_size > mem_size)
    working = SaturatingAdd(working, box_file_bytes);
  plan.working_bytes = working;
  return plan;
}

void ReadCheckedBox(hid_t dataset, hid_t mem_type, const std::vector<hsize_t>& start,
                    const std::vector<hsize_t>& count, void* out, const FailFn& fail) {
  const CheckedRead plan = PlanCheckedRead(dataset, mem_type, start, count, fail);
  if (plan.box_bytes == 0) return;
  const H5Id dcpl(H5Dget_create_plist(dataset), H5Pclose);
  if (!dcpl.valid()) fail("cannot read its layout");
  if (H5Pget_layout(dcpl.get()) != H5D_CHUNKED) {
    // Compact or contiguous: no filter; HDF5 converts the type.
    const H5Id file_space(H5Dget_space(dataset), H5Sclose);
    const H5Id mem_space(H5Screate_simple(static_cast<int>(count.size()), count.data(), nullptr), H5Sclose);
    if (!file_space.valid() || !mem_space.valid() ||
        H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr) < 0 ||
        H5Dread(dataset, mem_type, mem_space.get(), file_space.get(), H5P_DEFAULT, out) < 0) {
      const std::string detail = TakeHdf5ErrorDetail();
      fail("cannot be read" + (detail.empty() ? std::string() : " (" + detail + ")"));
    }
    return;
  }
  const H5Id file_type(H5Dget_type(dataset), H5Tclose);
  if (!file_type.valid()) fail("cannot read its type");
  const auto unreadable = [&] {
    const std::string detail = TakeHdf5ErrorDetail();
    fail("cannot read its chunks" + (detail.empty() ? std::string() : " (" + detail + ")"));
  };
  if (H5Tequal(file_type.get(), mem_type) > 0) {
    if (!ReadBoxParallel(dataset, mem_type, start, count, out, fail)) unreadable();
    return;
  }
  // Decoded in the file's type, then converted in place (H5Tconvert) in a
  // buffer that holds the larger of the two types: `out` itself unless the
  // file's type is the larger.
  std::size_t n = 1;
  for (hsize_t c : count) n *= static_cast<std::size_t>(c);
  const std::size_t file_size = H5Tget_size(file_type.get()), mem_size = H5Tget_size(mem_type);
  std::vector<std::uint8_t> wider(file_size > mem_size ? n * file_size : 0);
  void* buffer = wider.empty() ? out : wider.data();
  if (!ReadBoxParallel(dataset, file_type.get(), start, count, buffer, fail)) unreadable();
  if (H5Tconvert(file_type.get(), mem_type, n, buffer, nullptr, H5P_DEFAULT) < 0) {
    const std::string detail = TakeHdf5ErrorDetail();
    fail("cannot convert its elements" + (detail.empty() ? std::string() : " (" + detail + ")"));
  }
  if (!wider.empty()) std::memcpy(out, wider.data(), n * mem_size);
}

ChunkCount CountChunks(hid_t dataset, const FailFn& fail) {
  ChunkCount c;
  const H5Id dcpl(H5Dget_create_plist(dataset), H5Pclose);
  if (!dcpl.valid()) fail("cannot read the dataset's layout");
  if (H5Pget_layout(dcpl.get()) != H5D_CHUNKED) return c;
  c.chunked = true;
  const H5Id space(H5Dget_space(dataset), H5Sclose);
  const int rank = space.valid() ? H5Sget_simple_extent_ndims(space.get()) : -1;
  if (rank <= 0) fail("cannot read the dataset's shape");
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank)), chunk(dims.size());
  if (H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr) < 0 || H5Pget_chunk(dcpl.get(), rank, chunk.data()) != rank)
    fail("cannot read the chunk shape");
  c.needed = 1;
  for (std::size_t d = 0; d < dims.size(); ++d) {
    if (chunk[d] == 0) fail("a chunk dimension is 0");
    if (__builtin_mul_overflow(c.needed, static_cast<std::size_t>((dims[d] + chunk[d] - 1) / chunk[d]), &c.needed))
      fail("its chunk grid has more chunks than any file holds");
  }
  hsize_t stored = 0;
  if (H5Dget_num_chunks(dataset, space.get(), &stored) < 0) fail("cannot count the stored chunks");
  c.stored = static_cast<std::size_t>(stored);
  return c;
}

}  // namespace filmcolor
