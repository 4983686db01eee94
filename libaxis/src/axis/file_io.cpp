#include "axisid/axis/file_io.hpp"

#include <nettle/sha2.h>

#include <fcntl.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>

#include "axisid/axis/errors.hpp"

namespace axisid {

namespace fs = std::filesystem;

namespace {

std::string errno_text(int e) { return std::strerror(e); }

std::string mib(std::uint64_t bytes) {
  char buf[48];
  if (bytes >= (1ull << 30) && bytes % (1ull << 30) == 0) {
    std::snprintf(buf, sizeof buf, "%llu GiB", static_cast<unsigned long long>(bytes >> 30));
  } else {
    std::snprintf(buf, sizeof buf, "%llu MiB", static_cast<unsigned long long>(bytes >> 20));
  }
  return buf;
}

struct Fd {
  int fd = -1;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

// ---- the registry of temporaries removed on SIGINT/SIGTERM/SIGHUP ----

std::mutex& registry_mutex() {
  static std::mutex m;
  return m;
}
std::set<std::string>& registry() {
  static std::set<std::string> s;
  return s;
}

std::set<pid_t>& children() {
  static std::set<pid_t> s;
  return s;
}

void remove_path(const fs::path& p) {
  std::error_code ec;
  fs::remove_all(p, ec);
}

// ---- outputs ----

/// A hidden name beside `target`: ".<name>.tmp-XXXXXX<ext>", the name cut so that the whole
/// stays within NAME_MAX (255 bytes) even for a legal 255-byte target name.
std::string hidden_template(const fs::path& target, const std::string& ext) {
  std::string name = target.filename().string();
  const std::size_t room = 255 - 1 - std::string(".tmp-XXXXXX").size() - ext.size();
  if (name.size() > room) name.resize(room);
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  // Appended, not "." + name: GCC 12 warns (-Wrestrict, a false positive) on that insert.
  std::string hidden = ".";
  hidden += name;
  hidden += ".tmp-XXXXXX";
  hidden += ext;
  return (dir / hidden).string();
}

bool is_empty_folder(const fs::path& p) {
  std::error_code ec;
  return fs::is_directory(p, ec) && fs::is_empty(p, ec) && !ec;
}

}  // namespace

double input_idle_timeout_seconds() {
  const char* env = std::getenv("AXISID_INPUT_TIMEOUT");
  if (env == nullptr || *env == '\0') return 10.0;
  char* end = nullptr;
  const double v = std::strtod(env, &end);
  if (end == env || *end != '\0' || !(v >= 0.01 && v <= 86400.0)) {
    throw std::invalid_argument("AXISID_INPUT_TIMEOUT: '" + std::string(env).substr(0, 40) +
                                "' is not a number of seconds in [0.01, 86400]");
  }
  return v;
}

std::string read_input(const fs::path& path, std::uint64_t max_bytes) {
  const std::string src = path.string();
  Fd f;
  f.fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (f.fd < 0) throw InputError(src, "", "cannot open file: " + errno_text(errno));
  struct stat st {};
  if (::fstat(f.fd, &st) != 0) throw InputError(src, "", "cannot open file: " + errno_text(errno));
  const std::string limit_text = "the limit for this input is " + mib(max_bytes);
  std::string out;
  if (S_ISDIR(st.st_mode)) throw InputError(src, "", "is a folder, not a file");
  if (S_ISREG(st.st_mode)) {
    if (static_cast<std::uint64_t>(st.st_size) > max_bytes) {
      throw InputError(
          src, "",
          "file of " + std::to_string(st.st_size) + " bytes is too large (" + limit_text + ")");
    }
    // The size and a page more: the read that finds the end needs no new buffer.
    out.reserve(static_cast<std::size_t>(st.st_size) + 4097);
  } else if (!S_ISFIFO(st.st_mode)) {
    throw InputError(src, "", "is not a regular file or a pipe (a device or a socket): not read");
  }
  const bool pipe = S_ISFIFO(st.st_mode);
  const double timeout = pipe ? input_idle_timeout_seconds() : 0.0;
  constexpr std::size_t chunk = 1 << 20;
  while (true) {
    if (pipe) {
      pollfd p{f.fd, POLLIN, 0};
      const int r = ::poll(&p, 1, static_cast<int>(std::ceil(timeout * 1000.0)));
      if (r < 0) {
        if (errno == EINTR) continue;
        throw InputError(src, "", "cannot read: " + errno_text(errno));
      }
      if (r == 0) {
        char t[32];
        std::snprintf(t, sizeof t, "%g", timeout);
        throw InputError(src, "",
                         std::string("pipe or FIFO delivered nothing for ") + t +
                             " s (no writer?); AXISID_INPUT_TIMEOUT sets the wait");
      }
    }
    const std::size_t old = out.size();
    // A regular file is read into the room reserved for it (one copy, no regrowth); a pipe in
    // chunks.
    const std::size_t want =
        pipe ? chunk : std::min(chunk, std::max<std::size_t>(4096, out.capacity() - old));
    out.resize(old + want);
    const ssize_t n = ::read(f.fd, out.data() + old, want);
    if (n < 0) {
      out.resize(old);
      if (errno == EINTR || errno == EAGAIN) continue;
      throw InputError(src, "", "cannot read: " + errno_text(errno));
    }
    out.resize(old + static_cast<std::size_t>(n));
    if (n == 0) break;
    if (out.size() > max_bytes) {
      throw InputError(
          src, "",
          "input larger than " + std::to_string(max_bytes) + " bytes (" + limit_text + ")");
    }
  }
  return out;
}

std::string read_file(const fs::path& path) { return read_input(path, limits::log_bytes); }

void check_allocation(double count, double item_bytes, const std::string& option,
                      const std::string& what) {
  const double bytes = count * item_bytes;
  if (!(bytes <= static_cast<double>(limits::output_bytes))) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.3g", bytes / double(1 << 20));
    throw std::invalid_argument(option + ": " + what + " would need " + buf +
                                " MiB, more than the memory budget of " +
                                mib(limits::output_bytes) + " (docs/reliability.md, \"Budgets\")");
  }
}

// ---- OutputSet ----

OutputSet::OutputSet(bool overwrite) : overwrite_(overwrite) {}

OutputSet::~OutputSet() {
  for (const auto& it : items_) {
    remove_path(it.staged);
    unregister_temporary(it.staged);
  }
}

void OutputSet::check_file(const fs::path& target) const {
  const std::string t = target.string();
  if (target.filename().empty()) throw InputError(t, "", "output is a folder name, not a file");
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw InputError(t, "", "the output folder '" + dir.string() + "' does not exist");
  }
  const auto st = fs::status(target, ec);
  if (!fs::exists(st)) return;
  if (!fs::is_regular_file(st)) {
    throw InputError(t, "",
                     "exists and is not a regular file (a device, folder, pipe or "
                     "socket): outputs are regular files; choose another name");
  }
  if (!overwrite_) throw InputError(t, "", "output exists; pass --force to overwrite it");
}

void OutputSet::check_folder(const fs::path& target) const {
  const std::string t = target.string();
  const fs::path parent = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(fs::absolute(target, ec).parent_path(), ec) &&
      !fs::is_directory(parent, ec)) {
    throw InputError(t, "", "the folder it would be created in does not exist");
  }
  const auto st = fs::status(target, ec);
  if (!fs::exists(st) || is_empty_folder(target)) return;
  if (!fs::is_directory(st)) throw InputError(t, "", "exists and is not a folder");
  if (!fs::exists(target / "index.html", ec)) {
    throw InputError(t, "",
                     "folder exists and is not an axisid report (no index.html): not "
                     "replaced; choose another name");
  }
  if (!overwrite_) {
    throw InputError((target / "index.html").string(), "",
                     "output exists; pass --force to overwrite it");
  }
}

fs::path OutputSet::add_file_path(const fs::path& target) {
  check_file(target);
  const std::string ext =
      target.extension().string().size() <= 16 ? target.extension().string() : std::string();
  std::string tmpl = hidden_template(target, ext);
  const int fd = ::mkstemps(tmpl.data(), static_cast<int>(ext.size()));
  if (fd < 0) {
    throw InputError(target.string(), "", "cannot create a temporary file: " + errno_text(errno));
  }
  register_temporary(tmpl);
  items_.push_back({target, tmpl, false});
  // mkstemp creates 0600; give the file the permissions a plain open() would (0666 & ~umask).
  const mode_t mask = ::umask(0);
  ::umask(mask);
  ::fchmod(fd, 0666 & ~mask);
  ::close(fd);
  return tmpl;
}

void OutputSet::add_file(const fs::path& target, std::string_view content) {
  const fs::path staged = add_file_path(target);
  const int fd = ::open(staged.c_str(), O_WRONLY | O_TRUNC | O_CLOEXEC);
  bool ok = fd >= 0;
  int err = ok ? 0 : errno;
  std::size_t written = 0;
  while (ok && written < content.size()) {
    const ssize_t n = ::write(fd, content.data() + written, content.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      ok = false;
      err = errno;
      break;
    }
    written += static_cast<std::size_t>(n);
  }
  if (ok && ::fsync(fd) != 0) {
    ok = false;
    err = errno;
  }
  if (fd >= 0 && ::close(fd) != 0 && ok) {
    ok = false;
    err = errno;
  }
  if (!ok) throw InputError(target.string(), "", "cannot write: " + errno_text(err));
}

fs::path OutputSet::add_folder(const fs::path& target) {
  check_folder(target);
  std::string tmpl = hidden_template(target, "");
  if (::mkdtemp(tmpl.data()) == nullptr) {
    throw InputError(target.string(), "", "cannot create a staging folder: " + errno_text(errno));
  }
  register_temporary(tmpl);
  items_.push_back({target, tmpl, true});
  // mkdtemp creates 0700; a report folder gets what mkdir would give it (0777 & ~umask).
  const mode_t mask = ::umask(0);
  ::umask(mask);
  ::chmod(tmpl.c_str(), 0777 & ~mask);
  return tmpl;
}

void OutputSet::commit() {
  // Every output was written and fsynced when staged; re-check the targets (another run may
  // have made one meanwhile), then put them in place.
  for (const auto& it : items_) {
    if (it.folder) {
      check_folder(it.target);
    } else {
      check_file(it.target);
    }
  }
  for (auto& it : items_) {
    const std::string t = it.target.string();
    int rc = 0;
    if (it.folder) {
      std::error_code ec;
      if (fs::exists(it.target, ec) && !is_empty_folder(it.target)) {
        // An old report: swap it out atomically, then remove it.
        rc = ::renameat2(AT_FDCWD, it.staged.c_str(), AT_FDCWD, it.target.c_str(), RENAME_EXCHANGE);
        if (rc == 0) {
          remove_path(it.staged);  // now the old report
        }
      } else {
        rc = ::rename(it.staged.c_str(), it.target.c_str());
      }
    } else if (overwrite_) {
      rc = ::rename(it.staged.c_str(), it.target.c_str());
    } else {
      // Exclusive: link() fails when the target exists, even if created a moment ago.
      rc = ::link(it.staged.c_str(), it.target.c_str());
      if (rc == 0) {
        ::unlink(it.staged.c_str());
      } else if (errno == EEXIST) {
        throw InputError(t, "",
                         "output exists (created by another run meanwhile); pass "
                         "--force to overwrite it");
      }
    }
    if (rc != 0) throw InputError(t, "", "cannot write: " + errno_text(errno));
    unregister_temporary(it.staged);
    it.staged.clear();
  }
  items_.clear();
}

void write_file_atomic(const fs::path& path, std::string_view content, bool overwrite) {
  OutputSet set(overwrite);
  set.add_file(path, content);
  set.commit();
}

// ---- interrupts ----

void register_temporary(const fs::path& p) {
  std::lock_guard lock(registry_mutex());
  registry().insert(p.string());
}

void unregister_temporary(const fs::path& p) {
  if (p.empty()) return;
  std::lock_guard lock(registry_mutex());
  registry().erase(p.string());
}

void register_child(int pid) {
  std::lock_guard lock(registry_mutex());
  children().insert(pid);
}

void unregister_child(int pid) {
  std::lock_guard lock(registry_mutex());
  children().erase(pid);
}

void install_interrupt_cleanup() {
  static std::once_flag once;
  std::call_once(once, [] {
    sigset_t set;
    sigemptyset(&set);
    for (const int sig : {SIGINT, SIGTERM, SIGHUP}) {
      // A signal the caller ignores (nohup, a background job) stays ignored.
      struct sigaction old {};
      if (::sigaction(sig, nullptr, &old) == 0 && old.sa_handler == SIG_IGN) continue;
      sigaddset(&set, sig);
    }
    pthread_sigmask(SIG_BLOCK, &set, nullptr);
    std::thread([set] {
      int sig = 0;
      while (sigwait(&set, &sig) != 0) {
      }
      // The lock is held until the process ends: a thread that sees its child die (the plot's
      // waitpid) blocks in unregister_child instead of reporting "gnuplot failed" and exiting 1
      // before the signal ends the process.
      std::lock_guard lock(registry_mutex());
      for (const pid_t child : children()) ::kill(child, SIGTERM);
      for (const auto& p : registry()) remove_path(p);
      // End the process by the signal itself, as the default action would have.
      ::signal(sig, SIG_DFL);
      sigset_t one;
      sigemptyset(&one);
      sigaddset(&one, sig);
      pthread_sigmask(SIG_UNBLOCK, &one, nullptr);
      ::raise(sig);
      ::_exit(128 + sig);
    }).detach();
  });
}

std::string sha256_hex(std::string_view bytes) {
  // GNU Nettle's SHA-256 (docs/dependencies.md).
  sha256_ctx ctx;
  sha256_init(&ctx);
  sha256_update(&ctx, bytes.size(), reinterpret_cast<const std::uint8_t*>(bytes.data()));
  std::uint8_t digest[SHA256_DIGEST_SIZE];
  sha256_digest(&ctx, SHA256_DIGEST_SIZE, digest);
  constexpr unsigned len = SHA256_DIGEST_SIZE;
  static constexpr char hex[] = "0123456789abcdef";
  std::string out;
  out.reserve(2 * len);
  for (unsigned int i = 0; i < len; ++i) {
    out.push_back(hex[digest[i] >> 4]);
    out.push_back(hex[digest[i] & 15]);
  }
  return out;
}

}  // namespace axisid
