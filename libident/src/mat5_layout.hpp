// Layout check of MATLAB level-5 .mat files: log_mat.cpp asks it about each variable before
// libmatio reads that variable. Private to libident (included by log_mat.cpp only).
//
// libmatio (1.5.23, Debian 12) sizes its allocations from fields of the file that it does not
// check against the file's bytes: the dimensions of a numeric matrix (malloc of
// dims product x class size in Mat_VarRead5), the element count of a cell, struct or function
// handle (ReadNextCell, ReadNextStructField: elements x fields, ReadNextFunctionHandle: one
// pointer per element, 40 GB from an 849-byte file), and inside compressed variables a zlib
// state copy per cell or struct element (an 8.6 KB file made it use 3 GB). Those container
// readers run inside Mat_VarReadNextInfo, before the caller sees the class of the variable.
//
// So the Walker reads the file as libmatio will and decides, for each top-level element in file
// order, whether libmatio may be handed it at all:
//  * every element is a variable (miMATRIX, or miCOMPRESSED holding one miMATRIX) and fits in
//    the file; compressed elements are inflated as a stream (nothing kept but a 32 KiB window;
//    all of a file's compressed elements together at most kMaxInflated bytes) and checked the
//    same way. When the reader keeps the inflated matrix for libmatio anyway (Walker::next's
//    `inflated`), a stream that inflates to exactly the matrix its first tag declares, within
//    both budgets, is inflated in one call of libdeflate instead (about 1.6 times zlib's speed;
//    any other stream takes the streaming path, so its problems read as they always did);
//  * a variable has well-formed array flags (8 bytes of miUINT32), dimensions (at least two
//    miINT32 values, none negative) and name (miINT8); every further sub-element tag fits in it;
//  * only the classes a log holds are passed on: char and numeric (logical included). A cell,
//    struct, object, sparse matrix, function handle or opaque object is refused from its array
//    flags, so libmatio's container readers never run; complex values are refused likewise;
//  * a numeric or char variable must have a data element of a type libmatio converts, holding at
//    least as many values as its dimensions declare (and those bytes must be there). libmatio
//    then allocates at most 8 bytes per byte of that data element (double from int8), so what it
//    allocates is bounded by the file's bytes (and kMaxInflated for compressed data).
// Both byte orders are checked ("IM" little-endian, "MI" big-endian, which libmatio byte-swaps).
#pragma once

#include <libdeflate.h>
#include <zlib.h>

#include "log_common.hpp"

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <string>
#include <string_view>

namespace axisid::ident::detail::mat5 {

/// All compressed elements of one file together may inflate to at most this many bytes.
inline constexpr std::size_t kMaxInflated = std::size_t{1} << 30;
/// Walker::next hands out at most this many inflated bytes in all (a reader's uncompressed copy
/// for libmatio); later compressed elements stay compressed (libmatio inflates them).
inline constexpr std::size_t kMaxPlainCopy = std::size_t{64} << 20;

/// One top-level element of a level-5 file, as the Walker found it: the n-th one is what
/// libmatio's n-th call of Mat_VarReadNextInfo reads.
struct Variable {
  std::size_t at = 0;   ///< byte offset of its tag in the file
  std::size_t end = 0;  ///< byte offset past its element (its tag's size)
  std::string name;     ///< as libmatio will read it (empty when unknown)
  std::string where;    ///< location for an InputError ("variable 'x'", "variable 3" or "")
  std::string problem;  ///< why libmatio must not read it; empty when it may
};

/// The MATLAB class names (array flags class field), as the reader's messages print them.
inline const char* class_name(unsigned c) {
  switch (c) {
    case 1: return "cell array";
    case 2: return "struct";
    case 3: return "object";
    case 4: return "char";
    case 5: return "sparse matrix";
    case 16: return "function handle";
    case 17: return "opaque object";
    case 0: return "empty";
    default: return "numeric";
  }
}

inline std::string unsupported_class_problem(unsigned c) {
  return std::string("unsupported type (") + class_name(c) +
         "): a log holds numeric vectors, numeric scalars and char rows";
}

namespace impl {

// Data types (miINT8 ... miUTF32) and the bytes of one value; 0 for the others.
inline std::size_t type_size(std::uint32_t t) {
  switch (t) {
    // clang-format off
    case 1: case 2: case 16: return 1;           // miINT8, miUINT8, miUTF8
    case 3: case 4: case 17: return 2;           // miINT16, miUINT16, miUTF16
    case 5: case 6: case 7: case 18: return 4;   // miINT32, miUINT32, miSINGLE, miUTF32
    case 9: case 12: case 13: return 8;          // miDOUBLE, miINT64, miUINT64
    // clang-format on
    default: return 0;
  }
}
// Types libmatio converts to a numeric class (Mat_VarReadNumeric5).
inline bool numeric_type(std::uint32_t t) {
  return (t >= 1 && t <= 7) || t == 9 || t == 12 || t == 13;
}
// Types libmatio reads as char data and the reader decodes (8-bit text, UTF-8, 16-bit units).
inline bool char_type(std::uint32_t t) { return t == 1 || t == 2 || t == 4 || t == 16 || t == 17; }

/// Bytes read in order, in the file's byte order: a range of the file, or the inflated bytes of a
/// compressed element. pos() is the file offset, or the offset in the inflated bytes.
class Source {
 public:
  explicit Source(bool swap, std::size_t pos) : pos_(pos), swap_(swap) {}
  Source(const Source&) = delete;
  Source& operator=(const Source&) = delete;
  virtual ~Source() = default;
  /// Copies the next n bytes to dst, or skips them when dst is null; false when the bytes end
  /// first (failure() then says why, or is empty for a plain end of data).
  virtual bool read(char* dst, std::size_t n) = 0;
  bool u32(std::uint32_t* v) {
    if (!read(reinterpret_cast<char*>(v), 4)) return false;
    if (swap_) *v = (*v >> 24) | ((*v >> 8) & 0xFF00u) | ((*v << 8) & 0xFF0000u) | (*v << 24);
    return true;
  }
  std::size_t pos() const { return pos_; }
  bool swap() const { return swap_; }
  const std::string& failure() const { return failure_; }

 protected:
  std::size_t pos_;
  std::string failure_;

 private:
  bool swap_;
};

/// The bytes [pos, end) of the file.
class PlainSource final : public Source {
 public:
  PlainSource(std::string_view b, std::size_t pos, std::size_t end, bool swap)
      : Source(swap, pos), b_(b), end_(end) {}
  bool read(char* dst, std::size_t n) override {
    if (n > end_ - pos_) return false;
    if (dst != nullptr) std::memcpy(dst, b_.data() + pos_, n);
    pos_ += n;
    return true;
  }

 private:
  std::string_view b_;
  std::size_t end_;
};

/// The inflated bytes of the zlib stream [at, at + n) of the file, at most `limit` of them;
/// nothing is kept but a 32 KiB window (and the bytes asked to be kept, see the constructor).
class InflateSource final : public Source {
 public:
  /// keep: when non-null, the inflated bytes are appended to it while it holds at most
  /// keep_limit of them (past that it is emptied and left alone: a stream inflating far beyond
  /// its matrix, a bomb, is never held in memory).
  InflateSource(std::string_view b, std::size_t at, std::size_t n, std::size_t limit, bool swap,
                std::size_t tag_at, std::string* keep = nullptr, std::size_t keep_limit = 0)
      : Source(swap, 0),
        keep_(keep),
        keep_limit_(keep_limit),
        limit_(limit),
        what_("compressed element at byte " + std::to_string(tag_at)) {
    zs_.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(b.data() + at));
    zs_.avail_in = static_cast<uInt>(n);
    if (inflateInit(&zs_) != Z_OK) {
      failure_ = "cannot start zlib";
      done_ = true;
    } else {
      started_ = true;
    }
  }
  ~InflateSource() override {
    if (started_) inflateEnd(&zs_);
  }
  bool read(char* dst, std::size_t n) override {
    while (n > 0) {
      if (used_ == have_ && !refill()) return false;
      const std::size_t k = std::min(n, have_ - used_);
      if (dst != nullptr) {
        std::memcpy(dst, buf_ + used_, k);
        dst += k;
      }
      used_ += k;
      pos_ += k;
      n -= k;
    }
    return true;
  }
  /// Bytes inflated so far.
  std::size_t inflated() const { return total_; }
  /// Lowers the limit of the bytes kept (once the matrix's declared size is known).
  void limit_keep(std::size_t n) { keep_limit_ = std::min(keep_limit_, n); }

 private:
  bool refill() {
    used_ = have_ = 0;
    while (!done_ && have_ == 0) {
      zs_.next_out = reinterpret_cast<Bytef*>(buf_);
      zs_.avail_out = sizeof buf_;
      const int rc = inflate(&zs_, Z_NO_FLUSH);
      have_ = sizeof buf_ - zs_.avail_out;
      if (rc == Z_STREAM_END) {
        done_ = true;
      } else if (rc == Z_BUF_ERROR) {  // no progress: the element ends inside the stream
        failure_ = what_ + " ends before its zlib stream does (truncated or corrupt file)";
        done_ = true;
      } else if (rc != Z_OK) {
        failure_ = what_ + " is not a valid zlib stream";
        done_ = true;
      }
      if (have_ > limit_ - total_) {
        failure_ = what_ + " inflates beyond the " + std::to_string(kMaxInflated) +
                   " bytes allowed for all compressed variables of a file together";
        done_ = true;
        have_ = 0;
      }
      total_ += have_;
      if (keep_ != nullptr && keep_->size() + have_ > keep_limit_) {
        keep_->clear();
        keep_ = nullptr;
      }
      if (keep_ != nullptr) keep_->append(buf_, have_);
    }
    return have_ > 0;
  }

  z_stream zs_{};
  std::string* keep_;
  std::size_t keep_limit_;
  char buf_[1 << 15];
  std::size_t have_ = 0, used_ = 0, total_ = 0, limit_;
  bool done_ = false, started_ = false;
  std::string what_;
};

/// A tag: a full element (8-byte tag, data padded to 8 bytes) or a small one (type, 1 to 4
/// bytes and the data in 8 bytes). For a full element, its data is still to be read.
struct Element {
  std::size_t at = 0;
  std::uint32_t type = 0;
  std::size_t bytes = 0;
  bool small = false;
  char small_data[4] = {};
};

inline std::string at_byte(std::size_t at, const std::string& ctx) {
  return "byte " + std::to_string(at) + ctx;
}

inline std::string too_big(std::size_t at, std::size_t n, std::size_t room,
                           const std::string& ctx) {
  return "element at " + at_byte(at, ctx) + " declares " + std::to_string(n) + " bytes, but only " +
         std::to_string(room) + " remain (truncated or corrupt file)";
}

inline std::uint64_t times(std::uint64_t n, std::uint32_t d) {
  constexpr auto top = std::numeric_limits<std::uint64_t>::max();
  return d == 0 ? 0 : n > top / d ? top : n * d;  // saturated
}

/// Checks the matrix whose sub-elements `s` holds from s.pos() up to `end`, a top-level
/// variable whose tag is at `at`; `ctx` locates inflated bytes (" (inside the compressed element
/// at byte N)"), `index` is the variable's 1-based number. Fills out->name, where, problem.
inline void check_variable(Source& s, std::size_t at, std::size_t end, const std::string& ctx,
                           std::size_t index, Variable* out) {
  const std::string matrix = "matrix at " + at_byte(at, ctx);
  auto corrupt = [&](const std::string& what) {
    out->problem = matrix + ": " + what + " (corrupt file)";
  };
  // Bytes that should be there and are not: only possible inside a compressed element.
  auto ended = [&] {
    out->problem =
        !s.failure().empty()
            ? s.failure()
            : matrix + ": its compressed element ends inside it (truncated or corrupt file)";
  };
  // Reads the next sub-element's tag into *e; false at the end of the matrix (a problem when
  // `need` names the element expected) or on a problem (out->problem set).
  auto next = [&](const char* need, Element* e) -> bool {
    if (s.pos() + 8 > end) {
      if (need != nullptr) corrupt(std::string("no ") + need + " element");
      return false;
    }
    e->at = s.pos();
    std::uint32_t first = 0, second = 0;
    if (!s.u32(&first)) return ended(), false;
    if ((first >> 16) != 0) {  // small data element (libmatio tests the same bits)
      e->small = true;
      e->type = first & 0xFFFF;
      e->bytes = first >> 16;
      if (!s.read(e->small_data, 4)) return ended(), false;
      if (e->bytes > 4 || e->type == 0 || e->type > 18) {
        return corrupt("bad small element at byte " + std::to_string(e->at)), false;
      }
      return true;
    }
    e->small = false;
    e->type = first;
    if (!s.u32(&second)) return ended(), false;
    e->bytes = second;
    if (e->type == 0 || e->type > 18) {
      return corrupt("unknown element type " + std::to_string(e->type) + " at byte " +
                     std::to_string(e->at)),
             false;
    }
    if (e->bytes > end - s.pos()) {
      out->problem = too_big(e->at, e->bytes, end - s.pos(), ctx);
      return false;
    }
    return true;
  };
  // Skips the rest of a full element: `left` data bytes and the padding to 8 bytes (within the
  // matrix).
  auto finish = [&](const Element& e, std::size_t left) -> bool {
    if (e.small) return true;
    const std::size_t padded = std::min((e.bytes + 7) / 8 * 8, end - e.at - 8);
    if (!s.read(nullptr, left + (padded - e.bytes))) return ended(), false;
    return true;
  };

  // Array flags: class, complex and logical bits (libmatio: buf[2] of the first 24 bytes).
  Element flags;
  if (!next("array flags", &flags)) return;
  if (flags.small || flags.type != 6 || flags.bytes != 8) {
    return corrupt("array flags must be 8 bytes of miUINT32");
  }
  std::uint32_t flag_word = 0, nzmax = 0;
  if (!s.u32(&flag_word) || !s.u32(&nzmax)) return ended();
  const unsigned cls = flag_word & 0xFF;
  const bool complex = (flag_word & 0x800) != 0;

  // Dimensions (not for opaque objects, whose second element is their name): their product.
  std::uint64_t count = 1;
  if (cls != 17) {
    Element d;
    if (!next("dimensions", &d)) return;
    if (d.small) return corrupt("the array flags and dimensions must be full elements");
    if (d.type != 5 || d.bytes < 8 || d.bytes % 4 != 0) {
      return corrupt("dimensions must be at least two miINT32 values");
    }
    for (std::size_t k = 0; k < d.bytes; k += 4) {
      std::uint32_t x = 0;
      if (!s.u32(&x)) return ended();
      if (static_cast<std::int32_t>(x) < 0) {
        return corrupt("negative dimension " + std::to_string(static_cast<std::int32_t>(x)));
      }
      count = times(count, x);
    }
    if (!finish(d, 0)) return;
  }

  // Name: miINT8 text, in the tag when 1 to 4 bytes (libmatio reads no name from another type,
  // and would then look for the data where the name is). Kept up to 4096 bytes, for messages.
  Element nm;
  if (!next("name", &nm)) return;
  if (nm.type != 1) return corrupt("the variable name must be miINT8 text");
  if (nm.small) {
    out->name.assign(nm.small_data, nm.bytes);
  } else {
    out->name.resize(std::min<std::size_t>(nm.bytes, 4096));
    if (!s.read(out->name.data(), out->name.size())) return ended();
    if (!finish(nm, nm.bytes - out->name.size())) return;
  }
  out->name = std::string(out->name.c_str());  // libmatio's name ends at a NUL byte
  if (out->name.empty()) {
    out->where = "variable " + std::to_string(index);
    out->problem = "variable without a name";
    return;
  }
  out->where = "variable '" + printable_name(out->name) + "'";

  // Only char and numeric variables reach libmatio; the others are refused from their flags.
  const bool is_char = cls == 4, is_numeric = cls >= 6 && cls <= 15;
  if (cls == 0 || cls > 17) return corrupt("unknown array class " + std::to_string(cls));
  if (!is_char && !is_numeric) {
    out->problem = unsupported_class_problem(cls);
    return;
  }
  if (complex) {
    out->problem = "complex values are not supported";
    return;
  }

  // The data element: a type libmatio converts, and at least as many values as declared.
  Element data;
  const bool has_data = next(nullptr, &data);
  if (!out->problem.empty()) return;
  if (count > 0 && !has_data) {
    out->problem =
        "declares " + std::to_string(count) + " values but has no data element (corrupt file)";
    return;
  }
  if (count > 0 && (is_numeric ? !numeric_type(data.type) : !char_type(data.type))) {
    out->problem = std::string(is_char ? "char" : "numeric") + " data stored as element type " +
                   std::to_string(data.type) + ", which is not read (corrupt or unsupported file)";
    return;
  }
  if (count > 0 && data.bytes / type_size(data.type) < count) {
    out->problem = "declares " + std::to_string(count) + " values, but its data element at " +
                   at_byte(data.at, ctx) + " holds " +
                   std::to_string(data.bytes / type_size(data.type)) +
                   " (truncated or corrupt file)";
    return;
  }
  // Those bytes are there (inflating them, for a compressed element), and so is every further
  // sub-element, each within the matrix.
  if (has_data && !finish(data, data.bytes)) return;
  for (Element e; has_data && next(nullptr, &e);) {
    if (!finish(e, e.bytes)) return;
  }
}

}  // namespace impl

/// The first 8 bytes the zlib stream [p, p + n) inflates to; false when it does not give that
/// many (a corrupt or short stream).
inline bool inflate_head(const char* p, std::size_t n, char out[8]) {
  z_stream zs{};
  if (inflateInit(&zs) != Z_OK) return false;
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(p));
  zs.avail_in = static_cast<uInt>(n);
  zs.next_out = reinterpret_cast<Bytef*>(out);
  zs.avail_out = 8;
  int rc = Z_OK;
  while (rc == Z_OK && zs.avail_out > 0) rc = inflate(&zs, Z_SYNC_FLUSH);
  const bool ok = zs.avail_out == 0;
  inflateEnd(&zs);
  return ok;
}

/// Walks the top-level elements of the level-5 file `bytes` (its 128-byte header included;
/// "IM" or "MI" byte order) in file order, checking each before libmatio reads it.
class Walker {
 public:
  explicit Walker(std::string_view bytes)
      : bytes_(bytes), swap_(bytes.size() >= 128 && bytes[126] == 'M' && bytes[127] == 'I') {}

  /// The next top-level element into *out; false at the end of the file (or after an element
  /// with a problem, which must be the last one read). With `inflated` non-null, a compressed
  /// element without a problem leaves there its matrix inflated, as an uncompressed element
  /// libmatio may read instead (its stream was inflated for the check anyway); empty for any
  /// other element, for a matrix whose size is not a multiple of 8, and past kMaxPlainCopy
  /// inflated bytes in all.
  bool next(Variable* out, std::string* inflated = nullptr) {
    using namespace impl;
    if (stopped_ || pos_ + 8 > bytes_.size()) return false;
    *out = Variable{};
    out->at = pos_;
    if (inflated != nullptr) inflated->clear();
    const std::size_t index = ++index_;
    PlainSource file(bytes_, pos_, bytes_.size(), swap_);
    std::uint32_t type = 0, n32 = 0;
    file.u32(&type);
    file.u32(&n32);
    const std::size_t n = n32, room = bytes_.size() - pos_ - 8;
    if (type != 14 && type != 15) {
      // libmatio stops at such an element and would silently drop every variable after it.
      out->problem = "element at byte " + std::to_string(pos_) + " is not a variable (type " +
                     std::to_string(type) + "; expected miMATRIX or miCOMPRESSED) (corrupt file)";
    } else if (n > room) {
      out->problem = too_big(pos_, n, room, "");
    } else if (type == 14) {
      PlainSource s(bytes_, pos_ + 8, pos_ + 8 + n, swap_);
      check_variable(s, pos_, pos_ + 8 + n, "", index, out);
    } else if (inflated != nullptr && inflate_whole(n, index, inflated, out)) {
      // checked from its inflated bytes, in one piece
    } else {
      // Kept: the matrix and at most one buffer's worth past it, within the copy's budget.
      InflateSource z(bytes_, pos_ + 8, n, kMaxInflated - inflated_, swap_, pos_, inflated,
                      kMaxPlainCopy - plain_);
      const std::string ctx = inside_compressed();
      std::uint32_t inner = 0, m = 0;
      if (!z.u32(&inner) || !z.u32(&m)) {
        out->problem = !z.failure().empty() ? z.failure()
                                            : "compressed element at byte " + std::to_string(pos_) +
                                                  " holds less than a tag (corrupt file)";
      } else if (inner != 14) {
        out->problem = "compressed element at byte " + std::to_string(pos_) +
                       " does not hold a matrix (corrupt file)";
      } else {
        z.limit_keep(std::size_t{8} + m + (std::size_t{1} << 15));
        check_variable(z, 0, std::size_t{8} + m, ctx, index, out);
      }
      inflated_ += z.inflated();
      if (inflated != nullptr) {
        const std::size_t whole = std::size_t{8} + m;
        if (out->problem.empty() && m % 8 == 0 && inflated->size() >= whole &&
            plain_ + whole <= kMaxPlainCopy) {
          inflated->resize(whole);
          plain_ += whole;
        } else {
          inflated->clear();  // libmatio inflates it itself
        }
      }
    }
    out->end = pos_ + 8 + n;
    stopped_ = !out->problem.empty();
    pos_ += 8 + n;
    return true;
  }

 private:
  // The compressed element at pos_ (n bytes after its tag) inflated by libdeflate into *inflated
  // and checked there, when its stream inflates to exactly the miMATRIX its first tag declares
  // (a size that is a multiple of 8) and that fits both budgets; false, with nothing changed,
  // for any other stream (the streaming path then checks it, with its messages). Counts the
  // matrix's bytes, where the streaming path counts what it inflated up to its stop.
  bool inflate_whole(std::size_t n, std::size_t index, std::string* inflated, Variable* out) {
    using namespace impl;
    char head[8];
    if (!inflate_head(bytes_.data() + pos_ + 8, n, head)) return false;
    PlainSource tag({head, 8}, 0, 8, swap_);
    std::uint32_t inner = 0, m = 0;
    tag.u32(&inner);
    tag.u32(&m);
    const std::size_t whole = std::size_t{8} + m;
    // Deflate expands at most 1032 to 1: a larger declared size is not allocated on the word of
    // 8 bytes (the streaming path then refuses the stream as it ends short).
    if (inner != 14 || m % 8 != 0 || whole > kMaxInflated - inflated_ ||
        whole > kMaxPlainCopy - plain_ || whole > 1032 * n + 64)
      return false;
    if (!decompressor_) decompressor_.reset(libdeflate_alloc_decompressor());
    if (!decompressor_) return false;
    inflated->resize(whole);
    std::size_t got = 0;
    if (libdeflate_zlib_decompress(decompressor_.get(), bytes_.data() + pos_ + 8, n,
                                   inflated->data(), whole, &got) != LIBDEFLATE_SUCCESS ||
        got != whole) {
      std::string().swap(*inflated);  // its capacity too: the streaming path keeps its own
      return false;
    }
    PlainSource s(*inflated, 8, whole, swap_);
    check_variable(s, 0, whole, inside_compressed(), index, out);
    inflated_ += whole;
    if (out->problem.empty()) {
      plain_ += whole;
    } else {
      inflated->clear();
    }
    return true;
  }
  // Where inflated bytes of the compressed element at pos_ are, in a problem's message.
  std::string inside_compressed() const {
    return " (inside the compressed element at byte " + std::to_string(pos_) + ")";
  }
  struct FreeDecompressor {
    void operator()(libdeflate_decompressor* d) const { libdeflate_free_decompressor(d); }
  };

  std::string_view bytes_;
  bool swap_;
  std::size_t pos_ = 128, index_ = 0, inflated_ = 0, plain_ = 0;
  bool stopped_ = false;
  std::unique_ptr<libdeflate_decompressor, FreeDecompressor> decompressor_;
};

}  // namespace axisid::ident::detail::mat5
