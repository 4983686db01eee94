// Writes the small synthetic .mat seed corpus of fuzz_log_mat (tests/fuzz/corpus/log_mat/):
//   make_mat_seeds <folder>
// Valid logs (doubles, int32, single, char units, compressed) and refusals (matrix, struct,
// cell, complex, NaN). No real data: every value is computed here.
#include <matio.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace {

struct File {
  mat_t* m;
  explicit File(const std::string& path) : m(Mat_CreateVer(path.c_str(), nullptr, MAT_FT_MAT5)) {}
  ~File() {
    if (m) Mat_Close(m);
  }
};

template <typename T>
void put(File& f, const char* name, matio_classes c, matio_types t, std::vector<T> v,
         std::size_t rows, std::size_t cols, matio_compression z = MAT_COMPRESSION_NONE) {
  std::size_t dims[2] = {rows, cols};
  matvar_t* var = Mat_VarCreate(name, c, t, 2, dims, v.data(), 0);
  if (var == nullptr || Mat_VarWrite(f.m, var, z) != 0)
    std::fprintf(stderr, "cannot write %s\n", name);
  Mat_VarFree(var);
}

void text(File& f, const char* name, std::string s) {
  std::vector<char> v(s.begin(), s.end());
  put(f, name, MAT_C_CHAR, MAT_T_UINT8, v, 1, v.size());
}

std::vector<double> ramp(int n, double step, double offset = 0) {
  std::vector<double> v(n);
  for (int k = 0; k < n; ++k) v[k] = offset + k * step;
  return v;
}

std::vector<double> square(int n, double a) {
  std::vector<double> v(n);
  for (int k = 0; k < n; ++k) v[k] = (k / 8) % 2 ? -a : a;
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_mat_seeds <folder>\n");
    return 2;
  }
  const std::string dir = argv[1];
  const int n = 32;
  {
    File f(dir + "/ok_doubles.mat");
    put(f, "t", MAT_C_DOUBLE, MAT_T_DOUBLE, ramp(n, 1e-3), n, 1);
    put(f, "u", MAT_C_DOUBLE, MAT_T_DOUBLE, square(n, 300), n, 1);
    put(f, "w", MAT_C_DOUBLE, MAT_T_DOUBLE, ramp(n, 0.25, -4), n, 1);
    put(f, "sample_time", MAT_C_DOUBLE, MAT_T_DOUBLE, std::vector<double>{1e-3}, 1, 1);
    text(f, "units", "t s, u mA, w rad/s");
    text(f, "controller", "velocity_pi");
  }
  {
    File f(dir + "/ok_emps_like_names_rows.mat");  // row vectors, foreign names (vir, qm, qg)
    put(f, "t", MAT_C_DOUBLE, MAT_T_DOUBLE, ramp(n, 1e-3), 1, n);
    put(f, "vir", MAT_C_DOUBLE, MAT_T_DOUBLE, square(n, 2.5), 1, n);
    put(f, "qm", MAT_C_DOUBLE, MAT_T_DOUBLE, ramp(n, 1e-4), 1, n);
    put(f, "qg", MAT_C_DOUBLE, MAT_T_DOUBLE, ramp(n, 1.1e-4), 1, n);
    put(f, "kp", MAT_C_DOUBLE, MAT_T_DOUBLE, std::vector<double>{160.18}, 1, 1);
  }
  {
    File f(dir + "/ok_integer_and_single.mat");
    std::vector<std::int32_t> counts(n);
    for (int k = 0; k < n; ++k) counts[k] = k * 7 - 100;
    std::vector<float> u(n);
    for (int k = 0; k < n; ++k) u[k] = static_cast<float>(std::sin(0.3 * k));
    put(f, "t", MAT_C_DOUBLE, MAT_T_DOUBLE, ramp(n, 1e-4), n, 1);
    put(f, "q", MAT_C_INT32, MAT_T_INT32, counts, n, 1);
    put(f, "u", MAT_C_SINGLE, MAT_T_SINGLE, u, n, 1);
  }
  {
    File f(dir + "/ok_compressed.mat");
    put(f, "t", MAT_C_DOUBLE, MAT_T_DOUBLE, ramp(n, 1e-3), n, 1, MAT_COMPRESSION_ZLIB);
    put(f, "u", MAT_C_DOUBLE, MAT_T_DOUBLE, square(n, 1), n, 1, MAT_COMPRESSION_ZLIB);
  }
  {
    File f(dir + "/bad_matrix.mat");
    put(f, "t", MAT_C_DOUBLE, MAT_T_DOUBLE, ramp(n, 1e-3), n, 1);
    put(f, "u", MAT_C_DOUBLE, MAT_T_DOUBLE, ramp(2 * n, 1), n, 2);
  }
  {
    File f(dir + "/bad_nan_and_decreasing_time.mat");
    auto t = ramp(n, 1e-3);
    t[5] = t[4];
    auto u = square(n, 1);
    u[7] = std::nan("");
    put(f, "t", MAT_C_DOUBLE, MAT_T_DOUBLE, t, n, 1);
    put(f, "u", MAT_C_DOUBLE, MAT_T_DOUBLE, u, n, 1);
  }
  {
    File f(dir + "/bad_struct_and_cell.mat");
    put(f, "t", MAT_C_DOUBLE, MAT_T_DOUBLE, ramp(n, 1e-3), n, 1);
    std::size_t dims[2] = {1, 1};
    const char* fields[] = {"a"};
    matvar_t* s = Mat_VarCreateStruct("s", 2, dims, fields, 1);
    std::size_t one[2] = {1, 1};
    double x = 1.0;
    Mat_VarSetStructFieldByName(s, "a", 0,
                                Mat_VarCreate("a", MAT_C_DOUBLE, MAT_T_DOUBLE, 2, one, &x, 0));
    Mat_VarWrite(f.m, s, MAT_COMPRESSION_NONE);
    Mat_VarFree(s);
    matvar_t* cells[2] = {Mat_VarCreate(nullptr, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, one, &x, 0),
                          nullptr};
    matvar_t* c = Mat_VarCreate("c", MAT_C_CELL, MAT_T_CELL, 2, dims, cells, 0);
    Mat_VarWrite(f.m, c, MAT_COMPRESSION_NONE);
    Mat_VarFree(c);
  }
  {
    File f(dir + "/bad_complex.mat");
    put(f, "t", MAT_C_DOUBLE, MAT_T_DOUBLE, ramp(4, 1e-3), 4, 1);
    double re[4] = {1, 2, 3, 4}, im[4] = {0, 1, 0, 1};
    mat_complex_split_t z{re, im};
    std::size_t dims[2] = {4, 1};
    matvar_t* v = Mat_VarCreate("u", MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, &z, MAT_F_COMPLEX);
    Mat_VarWrite(f.m, v, MAT_COMPRESSION_NONE);
    Mat_VarFree(v);
  }
  return 0;
}
