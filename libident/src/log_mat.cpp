// MATLAB .mat logs through libmatio. matio types never leave this file.
#include <matio.h>

#include <algorithm>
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

#include <unistd.h>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"
#include "axisid/ident/log_io.hpp"
#include "log_common.hpp"
#include "mat5_layout.hpp"

namespace axisid::ident {

namespace {

// matio reports problems through a log function that prints by default; libraries never print,
// and every failure is turned into an InputError here, so its messages are dropped.
void quiet_matio() {
  static std::once_flag once;
  std::call_once(once, [] {
    Mat_LogInitFunc("axisid", [](int, char*) {});
  });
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

}  // namespace

Experiment read_log_mat(const std::filesystem::path& path, const LogReadOptions& options) {
  detail::check_options(options);
  quiet_matio();
  const std::string src = path.string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw InputError(src, "", std::filesystem::exists(path, ec) ? "is not a regular file"
                                                                 : "cannot open file");
  }
  if (std::filesystem::file_size(path, ec) == 0) {
    throw InputError(src, "", "empty file: not a MATLAB .mat file");
  }
  const std::string bytes = axisid::read_file(path);
  // Level 5 and 7.3 files start with a 128-byte header ending in the version (0x0100 or
  // 0x0200) and the endian mark "IM"/"MI". Anything else would be tried by libmatio as a
  // MATLAB 4 file, whose header fields it trusts (a 59-byte file made it clear gigabytes).
  const bool v5_header =
      bytes.size() >= 128 &&
      ((bytes[126] == 'I' && bytes[127] == 'M' && bytes[124] == 0 && (bytes[125] == 1 || bytes[125] == 2)) ||
       (bytes[126] == 'M' && bytes[127] == 'I' && bytes[125] == 0 && (bytes[124] == 1 || bytes[124] == 2)));
  if (!v5_header) {
    throw InputError(src, "", "not a MATLAB level-5 or 7.3 .mat file (no 128-byte MAT header; "
                              "MATLAB 4 files are not read)");
  }
  // A level-5 file is read by libmatio one variable at a time, each only after the layout
  // check (mat5_layout.hpp) passed it; 7.3 files are HDF5 and go to libmatio unchecked.
  const bool level5 = bytes[126] == 'I' ? bytes[125] == 1 : bytes[124] == 1;
  detail::mat5::Walker layout(bytes);
  MatFile mat(Mat_Open(src.c_str(), MAT_ACC_RDONLY));
  if (!mat) {
    throw InputError(src, "", "not a readable MATLAB .mat file (level 5 or 7.3)");
  }
  detail::RawLog raw;
  raw.source = src;
  raw.name = options.experiment_name.empty() ? path.stem().string() : options.experiment_name;
  raw.header_location = "";
  raw.column_where = [](const std::string& var) { return var_where(var); };
  raw.locate = [](std::size_t row, const std::string& var) {
    return var_where(var) + ", element " + std::to_string(row + 1);
  };
  std::size_t count = 0;
  std::set<std::string> seen;
  while (true) {
    detail::mat5::Variable checked;
    if (level5) {
      if (!layout.next(&checked)) break;  // every element read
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
    if (info->name == nullptr) {
      throw InputError(src, "variable " + std::to_string(count), "variable without a name");
    }
    const std::string name = info->name;
    const std::string where = var_where(name);
    if (!seen.insert(name).second) {
      throw InputError(src, where, "appears twice in the file (corrupt file)");
    }
    if (info->class_type == MAT_C_CELL || info->class_type == MAT_C_STRUCT ||
        info->class_type == MAT_C_OBJECT || info->class_type == MAT_C_SPARSE ||
        info->class_type == MAT_C_FUNCTION || info->class_type == MAT_C_OPAQUE) {
      throw InputError(src, where, detail::mat5::unsupported_class_problem(
                                       static_cast<unsigned>(info->class_type)));
    }
    if (info->isComplex) throw InputError(src, where, "complex values are not supported");
    if (info->rank != 2 || info->dims == nullptr) {
      throw InputError(src, where, "has " + std::to_string(info->rank) +
                                       " dimensions; a log holds vectors and scalars");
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
      throw InputError(src, where, "declares " + std::to_string(n) +
                                       " elements, more than the file can hold (corrupt file)");
    }
    MatVar read_by_name;
    if (!level5) read_by_name.reset(Mat_VarRead(mat.get(), name.c_str()));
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
      if (name == "units") {
        for (const auto& [col, unit] : detail::parse_units(text, src, where)) {
          (void)col;
          (void)unit;
        }
      }
      raw.metadata.emplace_back(name, text);
      continue;
    }
    std::vector<double> values;
    if (!to_doubles(*var, n, values)) {
      throw InputError(src, where, "unsupported data type");
    }
    if (n == 1 && name != "t") {
      if (name == "sample_time") {
        if (!(std::isfinite(values[0]) && values[0] > 0.0)) {
          throw InputError(src, where, "sample time is not a positive number of seconds");
        }
        raw.sample_time = values[0];
      }
      raw.metadata.emplace_back(name, detail::format_double(values[0]));
      continue;
    }
    raw.columns.push_back(detail::RawColumn{name, "", std::move(values)});
  }
  if (count == 0) throw InputError(src, "", "no variables: empty or corrupt .mat file");
  for (const auto& [k, v] : raw.metadata) {
    if (k != "units") continue;
    for (const auto& [col, unit] : detail::parse_units(v, src, var_where("units"))) {
      bool found = false;
      for (auto& c : raw.columns) {
        if (c.file_name == col) {
          c.unit = unit;
          found = true;
        }
      }
      for (const auto& m : options.column_map) {
        if (found) break;
        if (m.channel != col) continue;
        for (auto& c : raw.columns) {
          if (c.file_name == m.column) {
            c.unit = unit;
            found = true;
          }
        }
      }
      if (!found) {
        throw InputError(src, var_where("units"),
                         "unit given for variable '" + col + "', which is not a vector in the file");
      }
    }
  }
  return detail::finish_log(std::move(raw), options);
}

void write_log_mat(const std::filesystem::path& path, const Experiment& e, bool overwrite) {
  quiet_matio();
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
  struct Cleanup {
    fs::path d;
    ~Cleanup() {
      std::error_code ec;
      fs::remove_all(d, ec);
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
