#pragma once
// Small RAII helpers over the HDF5 C API, shared by the dataset and the
// prediction dumps. Internal to bridge/.

#include <hdf5.h>

#include <algorithm>

#include <stdexcept>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace intentloop::hdf5 {

inline constexpr hsize_t kChunkRows = 256;
/// For the long per-step tables (/states): fewer, larger chunks to deflate.
inline constexpr hsize_t kStateChunkRows = 4096;
/// Type conversion (strings) in strips of this many bytes.
inline constexpr std::size_t kConversionBufferBytes = 64 * 1024;

// An hid_t closed by the given function when it goes out of scope.
class Handle {
 public:
  Handle() = default;
  Handle(hid_t id, herr_t (*close)(hid_t), const std::string& what) : id_(id), close_(close) {
    if (id_ < 0) throw std::runtime_error("HDF5: cannot " + what);
  }
  Handle(Handle&& o) noexcept : id_(std::exchange(o.id_, -1)), close_(o.close_) {}
  Handle& operator=(Handle&& o) noexcept {
    reset();
    id_ = std::exchange(o.id_, -1);
    close_ = o.close_;
    return *this;
  }
  ~Handle() { reset(); }
  void reset() {
    if (id_ >= 0 && close_ != nullptr) close_(id_);
    id_ = -1;
  }
  hid_t get() const { return id_; }

 private:
  hid_t id_ = -1;
  herr_t (*close_)(hid_t) = nullptr;
};

inline void check(herr_t status, const std::string& what) {
  if (status < 0) throw std::runtime_error("HDF5: cannot " + what);
}

inline Handle string_type() {
  Handle t(H5Tcopy(H5T_C_S1), H5Tclose, "copy the string type");
  check(H5Tset_size(t.get(), H5T_VARIABLE), "make a variable-length string type");
  check(H5Tset_cset(t.get(), H5T_CSET_UTF8), "set UTF-8");
  return t;
}

// Object times off: the same samples must give the same bytes.
inline Handle group_props() {
  Handle p(H5Pcreate(H5P_GROUP_CREATE), H5Pclose, "create group properties");
  check(H5Pset_obj_track_times(p.get(), false), "turn off group times");
  return p;
}

// A dataset of rows of shape `row` that grows along its first dimension.
class Column {
 public:
  Column() = default;
  Column(hid_t parent, const std::string& name, hid_t type, std::vector<hsize_t> row, bool compress,
         hsize_t chunk_rows = kChunkRows)
      : name_(name), type_(type), row_(std::move(row)) {
    std::vector<hsize_t> dims = {0}, max = {H5S_UNLIMITED}, chunk = {chunk_rows};
    for (hsize_t d : row_) {
      dims.push_back(d);
      max.push_back(d);
      chunk.push_back(d);
    }
    Handle space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), max.data()), H5Sclose, "create a dataspace");
    Handle dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, "create dataset properties");
    check(H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data()), "chunk " + name);
    check(H5Pset_obj_track_times(dcpl.get(), false), "turn off times of " + name);
    if (compress) {
      // Every row is written before it is read: no zeroing of each new chunk
      // first. (Compressed columns are numbers; HDF5 needs a fill for strings.)
      check(H5Pset_fill_time(dcpl.get(), H5D_FILL_TIME_NEVER), "turn off the fill of " + name);
      check(H5Pset_shuffle(dcpl.get()), "shuffle " + name);
      check(H5Pset_deflate(dcpl.get(), 1), "compress " + name);  // level 1: most of the gain, a fraction of the time
    }
    dataset_ = Handle(H5Dcreate2(parent, name.c_str(), type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT), H5Dclose,
                      "create dataset " + name);
    // HDF5 zeroes its type-conversion buffer (1 MiB by default) on every
    // write that converts, as each string column's does; our batches need a
    // small one.
    transfer_ = Handle(H5Pcreate(H5P_DATASET_XFER), H5Pclose, "create transfer properties");
    check(H5Pset_buffer(transfer_.get(), kConversionBufferBytes, nullptr, nullptr), "size the conversion buffer of " + name);
  }

  void append(const void* data, hsize_t rows) {
    if (rows == 0) return;
    std::vector<hsize_t> size = {rows_ + rows}, start = {rows_}, count = {rows};
    for (hsize_t d : row_) {
      size.push_back(d);
      start.push_back(0);
      count.push_back(d);
    }
    check(H5Dset_extent(dataset_.get(), size.data()), "extend " + name_);
    Handle file_space(H5Dget_space(dataset_.get()), H5Sclose, "get the space of " + name_);
    check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr),
          "select rows of " + name_);
    Handle mem_space(H5Screate_simple(static_cast<int>(count.size()), count.data(), nullptr), H5Sclose, "create a memory space");
    check(H5Dwrite(dataset_.get(), type_, mem_space.get(), file_space.get(), transfer_.get(), data), "write " + name_);
    rows_ += rows;
  }

 private:
  std::string name_;
  hid_t type_ = -1;
  std::vector<hsize_t> row_;
  hsize_t rows_ = 0;
  Handle dataset_;
  Handle transfer_;
};

// A fixed-size byte blob in 1 MiB chunks, deflated (level 6: written once, read rarely).
inline void write_blob(hid_t parent, const std::string& name, const std::string& bytes) {
  const hsize_t size = bytes.size(), chunk = std::min<hsize_t>(std::max<hsize_t>(size, 1), hsize_t{1} << 20);
  Handle space(H5Screate_simple(1, &size, nullptr), H5Sclose, "create a dataspace");
  Handle dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, "create dataset properties");
  check(H5Pset_chunk(dcpl.get(), 1, &chunk), "chunk " + name);
  check(H5Pset_obj_track_times(dcpl.get(), false), "turn off times of " + name);
  check(H5Pset_deflate(dcpl.get(), 6), "compress " + name);
  Handle d(H5Dcreate2(parent, name.c_str(), H5T_NATIVE_UINT8, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT), H5Dclose,
           "create dataset " + name);
  if (size > 0) check(H5Dwrite(d.get(), H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, bytes.data()), "write " + name);
}

inline void write_attribute(hid_t object, const char* name, hid_t type, const void* value) {
  Handle space(H5Screate(H5S_SCALAR), H5Sclose, "create a scalar space");
  Handle attr(H5Acreate2(object, name, type, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
              std::string("create attribute ") + name);
  check(H5Awrite(attr.get(), type, value), std::string("write attribute ") + name);
}

inline void write_string_attribute(hid_t object, const char* name, const std::string& value) {
  const Handle t = string_type();
  const char* p = value.c_str();
  write_attribute(object, name, t.get(), &p);
}

inline std::vector<const char*> c_strings(const std::vector<std::string>& v) {
  std::vector<const char*> out;
  out.reserve(v.size());
  for (const auto& s : v) out.push_back(s.c_str());
  return out;
}

/// The HDF5 memory type of a C++ number type.
template <class T>
hid_t native_type() {
  if constexpr (std::is_same_v<T, std::uint8_t>) return H5T_NATIVE_UINT8;
  else if constexpr (std::is_same_v<T, std::uint16_t>) return H5T_NATIVE_UINT16;
  else if constexpr (std::is_same_v<T, std::uint32_t>) return H5T_NATIVE_UINT32;
  else if constexpr (std::is_same_v<T, std::uint64_t>) return H5T_NATIVE_UINT64;
  else if constexpr (std::is_same_v<T, std::int32_t>) return H5T_NATIVE_INT32;
  else if constexpr (std::is_same_v<T, std::int64_t>) return H5T_NATIVE_INT64;
  else if constexpr (std::is_same_v<T, float>) return H5T_NATIVE_FLOAT;
  else {
    static_assert(std::is_same_v<T, double>, "no HDF5 type for this column");
    return H5T_NATIVE_DOUBLE;
  }
}

/// One field of every row, as a column.
template <class Row, class Field>
auto column_of(const std::vector<Row>& rows, Field&& field) {
  std::vector<std::decay_t<std::invoke_result_t<Field, const Row&>>> out;
  out.reserve(rows.size());
  for (const Row& r : rows) out.push_back(field(r));
  return out;
}

/// A table of `rows` rows: columns written whole, one after another, into
/// `parent` (the tables a file ends with, and the prediction dumps). Numbers
/// are compressed; strings are not (HDF5 needs a fill for them). A column's
/// values are its rows one after another, each of `row` dimensions.
class Table {
 public:
  Table(hid_t parent, hid_t string_type, hsize_t rows) : parent_(parent), string_type_(string_type), rows_(rows) {}

  template <class T>
  Table& numbers(const std::string& name, const std::vector<T>& values, std::vector<hsize_t> row = {}) {
    hsize_t per_row = 1;
    for (hsize_t d : row) per_row *= d;
    if (values.size() != rows_ * per_row) throw std::logic_error("column " + name + ": wrong number of values");
    Column(parent_, name, native_type<T>(), std::move(row), true).append(values.data(), rows_);
    return *this;
  }
  Table& strings(const std::string& name, const std::vector<std::string>& values) {
    if (values.size() != rows_) throw std::logic_error("column " + name + ": wrong number of values");
    const auto pointers = c_strings(values);
    Column(parent_, name, string_type_, {}, false).append(pointers.data(), rows_);
    return *this;
  }

 private:
  hid_t parent_;
  hid_t string_type_;
  hsize_t rows_;
};


}  // namespace intentloop::hdf5
