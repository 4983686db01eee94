// MATLAB .mat logs through libmatio. matio types never leave this file.
#include <hdf5.h>
#include <matio.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include <sys/mman.h>
#include <unistd.h>
#include <unordered_map>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"
#include "axisid/ident/log_io.hpp"
#include "log_common.hpp"
#include "mat5_layout.hpp"

namespace axisid::ident {

namespace {

// libmatio's log function is process state: set only when the host asked for it
// (set_matio_messages_quiet), at the first use of libmatio after the request.
std::atomic<int> g_matio_wanted{0};  // 0 leave alone, 1 quiet, 2 libmatio's default printer
std::mutex g_matio_mutex;
int g_matio_applied = 0;

void apply_matio_messages() {
  const int want = g_matio_wanted.load(std::memory_order_acquire);
  if (want == 0) return;
  std::lock_guard lock(g_matio_mutex);
  if (want == g_matio_applied) return;
  if (want == 1) {
    Mat_LogInitFunc("axisid", [](int, char*) {});
  } else {
    Mat_LogInit("axisid");
  }
  g_matio_applied = want;
}

struct MatFileCloser {
  void operator()(mat_t* m) const { Mat_Close(m); }
};
struct MatVarFree {
  void operator()(matvar_t* v) const { Mat_VarFree(v); }
};
using MatFile = std::unique_ptr<mat_t, MatFileCloser>;
using MatVar = std::unique_ptr<matvar_t, MatVarFree>;

template <typename T>
void append_as_double(const void* data, std::size_t n, std::vector<double>& out) {
  const T* p = static_cast<const T*>(data);
  for (std::size_t i = 0; i < n; ++i) out.push_back(static_cast<double>(p[i]));
}

/// Converts numeric data to doubles; false when the memory type is not a numeric one.
bool to_doubles(const matvar_t& v, std::size_t n, std::vector<double>& out) {
  out.reserve(n);
  switch (v.data_type) {
    case MAT_T_DOUBLE: append_as_double<double>(v.data, n, out); return true;
    case MAT_T_SINGLE: append_as_double<float>(v.data, n, out); return true;
    case MAT_T_INT8: append_as_double<std::int8_t>(v.data, n, out); return true;
    case MAT_T_UINT8: append_as_double<std::uint8_t>(v.data, n, out); return true;
    case MAT_T_INT16: append_as_double<std::int16_t>(v.data, n, out); return true;
    case MAT_T_UINT16: append_as_double<std::uint16_t>(v.data, n, out); return true;
    case MAT_T_INT32: append_as_double<std::int32_t>(v.data, n, out); return true;
    case MAT_T_UINT32: append_as_double<std::uint32_t>(v.data, n, out); return true;
    case MAT_T_INT64: append_as_double<std::int64_t>(v.data, n, out); return true;
    case MAT_T_UINT64: append_as_double<std::uint64_t>(v.data, n, out); return true;
    default: return false;
  }
}

std::string to_text(const matvar_t& v, std::size_t n) {
  std::string s;
  if (v.data == nullptr) return s;
  if (v.data_type == MAT_T_UINT16 || v.data_type == MAT_T_UTF16) {
    n = std::min(n, v.nbytes / 2);  // never past the data matio read
    const auto* p = static_cast<const std::uint16_t*>(v.data);
    for (std::size_t i = 0; i < n; ++i) s.push_back(p[i] < 128 ? static_cast<char>(p[i]) : '?');
  } else {
    const auto* p = static_cast<const char*>(v.data);
    s.assign(p, std::min(n, v.nbytes));
  }
  return s;
}

std::string var_where(const std::string& name) {
  return "variable '" + detail::printable_name(name) + "'";
}

/// libhdf5 prints its error stack on stderr by default (on a corrupt v7.3 file, through
/// libmatio). Silenced while one file is read, the previous handler put back after.
class QuietHdf5 {
 public:
  QuietHdf5() {
    H5Eget_auto2(H5E_DEFAULT, &func_, &data_);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~QuietHdf5() { H5Eset_auto2(H5E_DEFAULT, func_, data_); }
  QuietHdf5(const QuietHdf5&) = delete;
  QuietHdf5& operator=(const QuietHdf5&) = delete;

 private:
  H5E_auto2_t func_ = nullptr;
  void* data_ = nullptr;
};

/// What libmatio's v7.3 reader will allocate, checked before it runs: every dataset at the top
/// level must have its storage written (libhdf5 fills unwritten chunks with the fill value: a
/// 572 KB file declared 3e8 doubles and took 4.6 GB), and all of them together may declare at
/// most kMatDeclaredBytes (1 GiB, as the inflated data of a level-5 file).
constexpr std::uint64_t kMatDeclaredBytes = 1ull << 30;

void check_hdf5_layout(const std::string& path, const std::string& src) {
  struct Handle {
    hid_t id;
    herr_t (*close)(hid_t);
    ~Handle() {
      if (id >= 0) close(id);
    }
  };
  Handle file{H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose};
  if (file.id < 0) throw InputError(src, "", "not a readable MATLAB 7.3 .mat file (HDF5)");
  struct Context {
    std::string src;
    std::uint64_t declared = 0;
    std::string where, problem;
  } ctx{src, 0, "", ""};
  auto visit = [](hid_t group, const char* name, const H5L_info_t*, void* op) -> herr_t {
    auto& c = *static_cast<Context*>(op);
    H5O_info_t info{};
    if (H5Oget_info_by_name2(group, name, &info, H5O_INFO_BASIC, H5P_DEFAULT) < 0) {
      c.where = var_where(name);
      c.problem = "cannot read the object's header (corrupt file)";
      return 1;
    }
    if (info.type != H5O_TYPE_DATASET) return 0;
    Handle d{H5Dopen2(group, name, H5P_DEFAULT), H5Dclose};
    if (d.id < 0) {
      c.where = var_where(name);
      c.problem = "cannot open its data (corrupt file)";
      return 1;
    }
    Handle space{H5Dget_space(d.id), H5Sclose};
    Handle type{H5Dget_type(d.id), H5Tclose};
    const hssize_t n = space.id >= 0 ? H5Sget_simple_extent_npoints(space.id) : -1;
    const std::size_t size = type.id >= 0 ? H5Tget_size(type.id) : 0;
    H5D_space_status_t status{};
    if (n < 0 || size == 0 || H5Dget_space_status(d.id, &status) < 0) {
      c.where = var_where(name);
      c.problem = "cannot read its dimensions or type (corrupt file)";
      return 1;
    }
    if (n > 0 && status != H5D_SPACE_STATUS_ALLOCATED) {
      c.where = var_where(name);
      c.problem = "declares " + std::to_string(n) +
                  " values but its storage is not (fully) written (corrupt file)";
      return 1;
    }
    c.declared += static_cast<std::uint64_t>(n) * size;
    if (c.declared > kMatDeclaredBytes) {
      c.where = var_where(name);
      c.problem = "the variables declare more than 1 GiB of data (the limit for a .mat log)";
      return 1;
    }
    return 0;
  };
  const herr_t r = H5Literate(file.id, H5_INDEX_NAME, H5_ITER_NATIVE, nullptr, visit, &ctx);
  if (!ctx.problem.empty()) throw InputError(src, ctx.where, ctx.problem);
  if (r < 0) throw InputError(src, "", "cannot list the variables (corrupt HDF5 file)");
}

/// The bytes read once, in a private file libmatio (which reads from a path) opens, so the bytes
/// checked are the bytes parsed (a file replaced meanwhile does not matter). A level-5 file is
/// created in $TMPDIR, unlinked at once and opened as /proc/self/fd/N, so nothing is left behind
/// even by SIGKILL. libhdf5 cannot open a deleted file through /proc/self/fd/N (it resolves the
/// link to the file's former name), so a 7.3 file keeps a hidden name in $TMPDIR until the read
/// ends, removed on SIGINT/SIGTERM/SIGHUP too (register_temporary).
class AnonymousCopy {
 public:
  AnonymousCopy(std::string_view bytes, const std::string& src, bool named) {
    // Unnamed: a memory file (memfd), read through /proc/self/fd; the temporary directory when
    // the kernel has none. Against a file in /tmp on this project's VM: 0.3-0.5 ms less for
    // DATA_EMPS's 0.8 MB, written and read back by libmatio.
    if (!named) fd_ = ::memfd_create("axisid-mat", MFD_CLOEXEC);
    if (fd_ < 0) {
      std::string tmpl = (std::filesystem::temp_directory_path() / ".axisid-mat-XXXXXX").string();
      fd_ = ::mkstemp(tmpl.data());
      if (fd_ < 0) throw InputError(src, "", "cannot create a temporary copy for libmatio");
      if (named) {
        name_ = tmpl;
        axisid::register_temporary(name_);
      } else {
        ::unlink(tmpl.c_str());
      }
    }
    std::size_t done = 0;
    while (done < bytes.size()) {
      const ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        remove_name();
        ::close(fd_);
        throw InputError(src, "", "cannot write a temporary copy for libmatio");
      }
      done += static_cast<std::size_t>(n);
    }
    path_ = named ? name_ : "/proc/self/fd/" + std::to_string(fd_);
  }
  ~AnonymousCopy() {
    remove_name();
    ::close(fd_);
  }
  AnonymousCopy(const AnonymousCopy&) = delete;
  AnonymousCopy& operator=(const AnonymousCopy&) = delete;
  const std::string& path() const { return path_; }

 private:
  void remove_name() {
    if (name_.empty()) return;
    ::unlink(name_.c_str());
    axisid::unregister_temporary(name_);
    name_.clear();
  }
  int fd_ = -1;
  std::string name_;
  std::string path_;
};

}  // namespace

Experiment read_log_mat(const std::filesystem::path& path, const LogReadOptions& options) {
  detail::check_options(options);
  const std::string bytes = axisid::read_input(path, axisid::limits::log_bytes);
  return detail::parse_log_mat(
      bytes, path.string(),
      options.experiment_name.empty() ? path.stem().string() : options.experiment_name, options);
}

void set_matio_messages_quiet(bool quiet) noexcept {
  g_matio_wanted.store(quiet ? 1 : 2, std::memory_order_release);
}

namespace detail {

Experiment parse_log_mat(std::string_view bytes, const std::string& src, const std::string& name,
                         const LogReadOptions& options) {
  check_options(options);
  // On the reading thread: the libhdf5 error handler that libmatio's log set-up installs is the
  // calling thread's own (Debian's libhdf5 is built thread-safe, H5_HAVE_THREADSAFE).
  apply_matio_messages();
  if (bytes.empty()) throw InputError(src, "", "empty file: not a MATLAB .mat file");
  const bool v5_header =
      bytes.size() >= 128 && ((bytes[126] == 'I' && bytes[127] == 'M' && bytes[124] == 0 &&
                               (bytes[125] == 1 || bytes[125] == 2)) ||
                              (bytes[126] == 'M' && bytes[127] == 'I' && bytes[125] == 0 &&
                               (bytes[124] == 1 || bytes[124] == 2)));
  if (!v5_header) {
    throw InputError(src, "",
                     "not a MATLAB level-5 or 7.3 .mat file (no 128-byte MAT header; "
                     "MATLAB 4 files are not read)");
  }
  // A level-5 file is read by libmatio one variable at a time, each only after the layout
  // check (mat5_layout.hpp) passed it; 7.3 files are HDF5 and go to libmatio unchecked.
  const bool level5 = bytes[126] == 'I' ? bytes[125] == 1 : bytes[124] == 1;
  // Level 5: every element is checked first, in file order, up to the first with a problem
  // (raised when the loop below gets there, after libmatio read the ones before, as it always
  // was). libmatio then reads a copy with the checked elements uncompressed: the check
  // inflated each compressed variable already, and libmatio inflating it again was a quarter
  // of the read (3 ms of a 12 ms read of DATA_EMPS.mat).
  // A file without compressed variables is handed over as it is.
  std::vector<mat5::Variable> checked_all;
  std::string plain;
  if (level5) {
    mat5::Walker layout(bytes);
    std::vector<std::string> inflated;
    std::size_t total = 128;
    bool any = false;
    mat5::Variable v;
    for (std::string z; layout.next(&v, &z);) {
      if (v.problem.empty()) {
        total += z.empty() ? v.end - v.at : z.size();
        any = any || !z.empty();
      }
      checked_all.push_back(v);
      inflated.push_back(std::move(z));
    }
    if (any) {
      plain.reserve(total);
      plain.append(bytes.substr(0, 128));
      for (std::size_t k = 0; k < checked_all.size() && checked_all[k].problem.empty(); ++k) {
        const auto& e = checked_all[k];
        if (inflated[k].empty()) {
          plain.append(bytes.substr(e.at, e.end - e.at));
        } else {
          plain.append(inflated[k]);
        }
      }
    }
  }
  const AnonymousCopy copy(plain.empty() ? bytes : std::string_view(plain), src,
                           /*named=*/!level5);
  const QuietHdf5 quiet_hdf5;  // libhdf5's own stderr lines, for this read only
  if (!level5) check_hdf5_layout(copy.path(), src);
  MatFile mat(Mat_Open(copy.path().c_str(), MAT_ACC_RDONLY));
  if (!mat) {
    throw InputError(src, "", "not a readable MATLAB .mat file (level 5 or 7.3)");
  }
  RawLog raw;
  raw.source = src;
  raw.name = name;
  raw.header_location = "";
  raw.column_where = [](const std::string& var) { return var_where(var); };
  raw.locate = [](std::size_t row, const std::string& var) {
    return var_where(var) + ", element " + std::to_string(row + 1);
  };
  std::size_t count = 0;
  std::set<std::string> seen;
  for (std::size_t next = 0;; ++next) {
    mat5::Variable checked;
    if (level5) {
      if (next == checked_all.size()) break;  // every element read
      checked = checked_all[next];
      if (!checked.problem.empty()) throw InputError(src, checked.where, checked.problem);
    }
    // Level 5: a checked variable is read with its data in one pass (Mat_VarRead by name would
    // scan the file from its start again for every variable). 7.3: the header first.
    MatVar info(level5 ? Mat_VarReadNext(mat.get()) : Mat_VarReadNextInfo(mat.get()));
    if (!info) {
      if (!level5) break;
      // The check passed it, but libmatio stopped: never drop the rest of the file silently.
      throw InputError(src, checked.where,
                       "libmatio cannot read the variable at byte " + std::to_string(checked.at) +
                           " (corrupt file)");
    }
    ++count;
    if (count > kMaxLogColumns) {
      throw InputError(
          src, "",
          "more than " + std::to_string(kMaxLogColumns) + " variables, more than a log may have");
    }
    if (info->name == nullptr) {
      throw InputError(src, "variable " + std::to_string(count), "variable without a name");
    }
    const std::string vname = info->name;
    const std::string where = var_where(vname);
    if (!seen.insert(vname).second) {
      throw InputError(src, where, "appears twice in the file (corrupt file)");
    }
    if (info->class_type == MAT_C_CELL || info->class_type == MAT_C_STRUCT ||
        info->class_type == MAT_C_OBJECT || info->class_type == MAT_C_SPARSE ||
        info->class_type == MAT_C_FUNCTION || info->class_type == MAT_C_OPAQUE) {
      throw InputError(
          src, where,
          detail::mat5::unsupported_class_problem(static_cast<unsigned>(info->class_type)));
    }
    if (info->isComplex) throw InputError(src, where, "complex values are not supported");
    if (info->rank != 2 || info->dims == nullptr) {
      throw InputError(
          src, where,
          "has " + std::to_string(info->rank) + " dimensions; a log holds vectors and scalars");
    }
    const std::size_t rows = info->dims[0], cols = info->dims[1];
    if (rows == 0 || cols == 0) throw InputError(src, where, "is empty");
    if (rows > 1 && cols > 1) {
      throw InputError(src, where,
                       "is a " + std::to_string(rows) + "x" + std::to_string(cols) +
                           " matrix; a log holds column vectors (one per channel)");
    }
    const std::size_t n = rows * cols;
    // Deflate expands at most ~1032:1: more elements than that cannot be in this file.
    if (static_cast<double>(n) > 1100.0 * static_cast<double>(bytes.size())) {
      throw InputError(src, where,
                       "declares " + std::to_string(n) +
                           " elements, more than the file can hold (corrupt file)");
    }
    MatVar read_by_name;
    if (!level5) read_by_name.reset(Mat_VarRead(mat.get(), vname.c_str()));
    const matvar_t* var = level5 ? info.get() : read_by_name.get();
    if (var == nullptr || var->data == nullptr) {
      throw InputError(src, where, "cannot read its data (truncated or corrupt file)");
    }
    if (var->rank != 2 || var->dims == nullptr || var->dims[0] != rows || var->dims[1] != cols) {
      throw InputError(src, where, "its data do not match its dimensions (corrupt file)");
    }
    if (var->class_type != MAT_C_CHAR && var->nbytes < n * Mat_SizeOf(var->data_type)) {
      throw InputError(src, where, "holds fewer values than its dimensions (corrupt file)");
    }
    if (var->class_type == MAT_C_CHAR) {
      const std::string text = to_text(*var, n);
      if (vname == "units") {
        for (const auto& [col, unit] : detail::parse_units(text, src, where)) {
          (void)col;
          (void)unit;
        }
      }
      raw.metadata.emplace_back(vname, text);
      continue;
    }
    std::vector<double> values;
    if (!to_doubles(*var, n, values)) {
      throw InputError(src, where, "unsupported data type");
    }
    if (n == 1 && vname != "t") {
      if (vname == "sample_time") {
        if (!(std::isfinite(values[0]) && values[0] > 0.0)) {
          throw InputError(src, where, "sample time is not a positive number of seconds");
        }
        raw.sample_time = values[0];
      }
      raw.metadata.emplace_back(vname, detail::format_double(values[0]));
      continue;
    }
    raw.columns.push_back(detail::RawColumn{vname, "", std::move(values)});
  }
  if (count == 0) throw InputError(src, "", "no variables: empty or corrupt .mat file");
  for (const auto& [k, v] : raw.metadata) {
    if (k != "units") continue;
    std::unordered_map<std::string, std::size_t> index;
    for (std::size_t j = 0; j < raw.columns.size(); ++j) index.emplace(raw.columns[j].file_name, j);
    for (const auto& [col, unit] : detail::parse_units(v, src, var_where("units"))) {
      bool found = false;
      if (const auto c = index.find(col); c != index.end()) {
        raw.columns[c->second].unit = unit;
        found = true;
      }
      for (const auto& m : options.column_map) {
        if (found) break;
        if (m.channel != col) continue;
        if (const auto c = index.find(m.column); c != index.end()) {
          raw.columns[c->second].unit = unit;
          found = true;
        }
      }
      if (!found) {
        throw InputError(src, var_where("units"),
                         "unit given for variable '" + printable_name(col) +
                             "', which is not a vector in the file");
      }
    }
  }
  return detail::finish_log(std::move(raw), options);
}

}  // namespace detail

void write_log_mat(const std::filesystem::path& path, const Experiment& e, bool overwrite) {
  apply_matio_messages();
  namespace fs = std::filesystem;
  if (!overwrite && fs::exists(path)) {
    throw InputError(path.string(), "", "output exists; pass --force to overwrite it");
  }
  // matio writes to a path: write into a private temporary folder, then install atomically.
  std::string tmpl = (fs::temp_directory_path() / "axisid-mat-XXXXXX").string();
  if (::mkdtemp(tmpl.data()) == nullptr) {
    throw InputError(path.string(), "", "cannot create a temporary folder");
  }
  const fs::path dir = tmpl;
  const fs::path tmp = dir / "log.mat";
  axisid::register_temporary(dir);  // removed on SIGINT/SIGTERM too
  struct Cleanup {
    fs::path d;
    ~Cleanup() {
      std::error_code ec;
      fs::remove_all(d, ec);
      axisid::unregister_temporary(d);
    }
  } cleanup{dir};
  {
    MatFile mat(Mat_CreateVer(tmp.c_str(), nullptr, MAT_FT_MAT5));
    if (!mat) throw InputError(path.string(), "", "cannot create the .mat file");
    auto write_vector = [&](const std::string& name, const Eigen::VectorXd& v) {
      std::size_t dims[2] = {static_cast<std::size_t>(v.size()), 1};
      Eigen::VectorXd copy = v;
      MatVar var(Mat_VarCreate(name.c_str(), MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, copy.data(),
                               MAT_F_DONT_COPY_DATA));
      if (!var || Mat_VarWrite(mat.get(), var.get(), MAT_COMPRESSION_NONE) != 0) {
        throw InputError(path.string(), var_where(name), "cannot write the variable");
      }
    };
    auto write_text = [&](const std::string& name, std::string text) {
      std::size_t dims[2] = {1, text.size()};
      MatVar var(Mat_VarCreate(name.c_str(), MAT_C_CHAR, MAT_T_UINT8, 2, dims, text.data(),
                               MAT_F_DONT_COPY_DATA));
      if (!var || Mat_VarWrite(mat.get(), var.get(), MAT_COMPRESSION_NONE) != 0) {
        throw InputError(path.string(), var_where(name), "cannot write the variable");
      }
    };
    write_vector("t", e.t());
    std::string units = "t s";
    for (const auto& c : e.channels()) {
      write_vector(c.name, c.values);
      if (!c.unit.empty()) units += ", " + c.name + " " + c.unit;
    }
    write_text("units", units);
    write_vector("sample_time", Eigen::VectorXd::Constant(1, e.Ts()));
    for (const auto& [k, v] : e.metadata()) {
      char* end = nullptr;
      const double x = std::strtod(v.c_str(), &end);
      if (!v.empty() && end == v.c_str() + v.size() && std::isfinite(x) &&
          detail::format_double(x) == v) {
        write_vector(k, Eigen::VectorXd::Constant(1, x));
      } else {
        write_text(k, v);
      }
    }
  }
  axisid::write_file_atomic(path, axisid::read_file(tmp), true);
}

}  // namespace axisid::ident
