// libFuzzer harness: the dataset reader's own checks (bridge/data/dataset.cpp)
// on valid HDF5 files with damaged contents. Byte-level fuzzing of an .h5
// mostly tests HDF5 itself (tests/fuzz/README.md); here the fuzzer's bytes are
// a script of edits applied through the HDF5 API to a real recording: an
// element overwritten (indices out of range, NaN, infinities, empty or huge
// strings), a column shortened or lengthened, an object or a root attribute
// removed or changed. Every file stays readable by HDF5, so what is tested is
// whether our reader refuses inconsistent columns with an exception, never a
// crash or an out-of-bounds read. Base recordings: INTENTLOOP_FUZZ_BASES
// (colon-separated .h5 paths; run.sh passes tests/data/fuzz/*.h5).
#include <fuzzer/FuzzedDataProvider.h>
#include <hdf5.h>
#include <unistd.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "bridge/data/dataset.hpp"

namespace {

struct Object {  // a dataset or a root attribute of a base file
  std::string path;
  H5T_class_t type_class = H5T_NO_CLASS;
  std::size_t element_bytes = 0;
  bool is_signed = false;
  bool is_attribute = false;
  std::vector<hsize_t> dims;
};

struct Base {
  std::string bytes;
  std::vector<Object> objects;
};

Object describe(hid_t space, hid_t type, std::string path, bool is_attribute) {
  Object o{std::move(path), H5Tget_class(type), H5Tget_size(type), false, is_attribute, {}};
  if (o.type_class == H5T_INTEGER) o.is_signed = H5Tget_sign(type) == H5T_SGN_2;
  if (H5Tis_variable_str(type) > 0) o.type_class = H5T_STRING;
  const int rank = H5Sget_simple_extent_ndims(space);
  o.dims.resize(rank > 0 ? static_cast<std::size_t>(rank) : 0);
  if (rank > 0) H5Sget_simple_extent_dims(space, o.dims.data(), nullptr);
  return o;
}

herr_t collect(hid_t root, const char* name, const H5O_info_t* info, void* out) {
  if (info->type != H5O_TYPE_DATASET) return 0;
  const hid_t d = H5Dopen2(root, name, H5P_DEFAULT);
  const hid_t space = H5Dget_space(d), type = H5Dget_type(d);
  static_cast<std::vector<Object>*>(out)->push_back(describe(space, type, name, false));
  H5Tclose(type), H5Sclose(space), H5Dclose(d);
  return 0;
}

herr_t collect_attribute(hid_t root, const char* name, const H5A_info_t*, void* out) {
  const hid_t a = H5Aopen(root, name, H5P_DEFAULT);
  const hid_t space = H5Aget_space(a), type = H5Aget_type(a);
  static_cast<std::vector<Object>*>(out)->push_back(describe(space, type, name, true));
  H5Tclose(type), H5Sclose(space), H5Aclose(a);
  return 0;
}

std::vector<Base> load_bases() {
  std::vector<Base> bases;
  const char* list = std::getenv("INTENTLOOP_FUZZ_BASES");
  std::stringstream paths(list ? list : "");
  for (std::string path; std::getline(paths, path, ':');) {
    if (path.empty()) continue;
    std::ifstream in(path, std::ios::binary);
    Base b{std::string(std::istreambuf_iterator<char>(in), {}), {}};
    const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    if (f < 0 || b.bytes.empty()) std::abort();  // a base that is not an .h5: the runner's mistake
    H5Ovisit2(f, H5_INDEX_NAME, H5_ITER_NATIVE, collect, &b.objects, H5O_INFO_BASIC);
    H5Aiterate2(f, H5_INDEX_NAME, H5_ITER_NATIVE, nullptr, collect_attribute, &b.objects);
    H5Fclose(f);
    bases.push_back(std::move(b));
  }
  if (bases.empty()) std::abort();  // INTENTLOOP_FUZZ_BASES names no file
  return bases;
}

// Values a reader's checks must survive, else any from the bytes.
double float_value(FuzzedDataProvider& in) {
  constexpr double kSpecial[] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                                 -std::numeric_limits<double>::infinity(), -1.0, 0.0, 1e300, -1e-300, 4.0};
  const std::uint8_t pick = in.ConsumeIntegral<std::uint8_t>();
  return pick < 64 ? kSpecial[pick % 8] : in.ConsumeFloatingPoint<double>();
}

std::int64_t integer_value(FuzzedDataProvider& in) {
  constexpr std::int64_t kSpecial[] = {0, 1, -1, 2, 255, 65535, std::numeric_limits<std::int32_t>::max(),
                                       std::numeric_limits<std::int64_t>::min()};
  const std::uint8_t pick = in.ConsumeIntegral<std::uint8_t>();
  return pick < 96 ? kSpecial[pick % 8] : in.ConsumeIntegral<std::int64_t>();
}

hid_t open_object(hid_t f, const Object& o) {
  return o.is_attribute ? H5Aopen(f, o.path.c_str(), H5P_DEFAULT) : H5Dopen2(f, o.path.c_str(), H5P_DEFAULT);
}
void close_object(const Object& o, hid_t h) { o.is_attribute ? H5Aclose(h) : H5Dclose(h); }

// Writes one value of o's type, at element `index` of a dataset or over the
// whole of an attribute.
void write_value(hid_t f, const Object& o, hsize_t index, FuzzedDataProvider& in) {
  const hid_t h = open_object(f, o);
  if (h < 0) return;  // removed by an earlier edit
  hid_t mem_type = -1;
  std::vector<unsigned char> buffer(16);
  std::string text;
  const char* text_ptr = nullptr;
  if (o.type_class == H5T_STRING) {
    text = in.ConsumeBool() ? std::string(in.ConsumeIntegralInRange<std::size_t>(0, 5000), 'x')
                            : in.ConsumeRandomLengthString(40);
    text_ptr = text.c_str();
    mem_type = H5Tcopy(H5T_C_S1);
    H5Tset_size(mem_type, H5T_VARIABLE);
    std::memcpy(buffer.data(), &text_ptr, sizeof text_ptr);
  } else if (o.type_class == H5T_FLOAT) {
    const double v = float_value(in);
    mem_type = H5Tcopy(H5T_NATIVE_DOUBLE);
    std::memcpy(buffer.data(), &v, sizeof v);
  } else if (o.type_class == H5T_INTEGER) {
    const std::int64_t v = integer_value(in);
    mem_type = H5Tcopy(o.is_signed ? H5T_NATIVE_INT64 : H5T_NATIVE_UINT64);
    std::memcpy(buffer.data(), &v, sizeof v);
  } else {
    close_object(o, h);
    return;
  }
  if (o.is_attribute) {
    if (o.dims.empty()) H5Awrite(h, mem_type, buffer.data());
  } else {
    const hid_t space = H5Dget_space(h);
    const hssize_t n = H5Sget_simple_extent_npoints(space);
    if (n > 0) {
      const int rank = H5Sget_simple_extent_ndims(space);
      std::vector<hsize_t> dims(static_cast<std::size_t>(rank)), at(static_cast<std::size_t>(rank));
      H5Sget_simple_extent_dims(space, dims.data(), nullptr);
      hsize_t flat = index % static_cast<hsize_t>(n);
      for (int k = rank - 1; k >= 0; --k) at[k] = flat % dims[k], flat /= dims[k];
      H5Sselect_elements(space, H5S_SELECT_SET, 1, at.data());
      const hsize_t one = 1;
      const hid_t mem = H5Screate_simple(1, &one, nullptr);
      H5Dwrite(h, mem_type, mem, space, H5P_DEFAULT, buffer.data());
      H5Sclose(mem);
    }
    H5Sclose(space);
  }
  H5Tclose(mem_type);
  close_object(o, h);
}

// A column shortened or lengthened along its first dimension (the writer
// makes every column chunked and extendible); new rows hold the fill value.
void resize(hid_t f, const Object& o, FuzzedDataProvider& in) {
  if (o.is_attribute || o.dims.empty()) return;
  const hid_t d = H5Dopen2(f, o.path.c_str(), H5P_DEFAULT);
  if (d < 0) return;
  std::vector<hsize_t> dims = o.dims;
  dims[0] = in.ConsumeIntegralInRange<hsize_t>(0, 2 * dims[0] + 3);
  H5Dset_extent(d, dims.data());
  H5Dclose(d);
}

void edit(hid_t f, const Base& base, FuzzedDataProvider& in) {
  const Object& o = base.objects[in.ConsumeIntegralInRange<std::size_t>(0, base.objects.size() - 1)];
  switch (in.ConsumeIntegralInRange(0, 9)) {
    case 0: resize(f, o, in); break;
    case 1: o.is_attribute ? H5Adelete(f, o.path.c_str()) : H5Ldelete(f, o.path.c_str(), H5P_DEFAULT); break;
    default: write_value(f, o, in.ConsumeIntegral<hsize_t>(), in); break;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::vector<Base> bases = [] {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // the edits fail quietly on removed objects
    // HDF5 keeps freed blocks for reuse without a limit: each open callocs a
    // metadata cache of about a megabyte, which (handed back to the system at
    // close, as by default) made fresh pages and their faults most of an
    // execution's time.
    H5set_free_list_limits(-1, -1, -1, -1, -1, -1);
    return load_bases();
  }();
  static const std::filesystem::path file =
      std::filesystem::temp_directory_path() / ("intentloop-fuzz-fields-" + std::to_string(::getpid()) + ".h5");
  FuzzedDataProvider in(data, size);
  const Base& base = bases[in.ConsumeIntegralInRange<std::size_t>(0, bases.size() - 1)];
  {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(base.bytes.data(), static_cast<std::streamsize>(base.bytes.size()));
  }
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  if (f < 0) std::abort();
  for (int edits = in.ConsumeIntegralInRange(1, 6); edits > 0 && in.remaining_bytes() > 0; --edits) edit(f, base, in);
  H5Fflush(f, H5F_SCOPE_GLOBAL);
  // Kept open while the readers run: HDF5 then shares one metadata cache
  // between the handles instead of setting up a new one per open, which was
  // most of an execution's time.
  try {
    const intentloop::Dataset d = intentloop::read_dataset(file);
    for (const intentloop::DatasetRun& run : d.runs) (void)intentloop::read_embedded_net(file, run);
    (void)intentloop::summarize_dataset(file);
  } catch (const std::exception&) {
    // Refused, with a message.
  }
  H5Fclose(f);
  return 0;
}
