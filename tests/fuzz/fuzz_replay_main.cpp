// Replay driver for the fuzz targets in the normal build (no libFuzzer): runs
// LLVMFuzzerTestOneInput on every corpus file and then on N deterministic
// pseudo-random mutations of each, so that every build checks the harnesses
// and the readers against damaged files (CTest: fuzz_replay_<target>).
//
//   fuzz_replay_<target> [--mutations N] [--seed S] [--dict FILE] [--timeout SECONDS]
//                        [--known-crashes-in LIBRARY] PATH...
//
// PATH is a file or a folder (its files, in name order).  Mutations are stacks
// of 1-4 edits — bit flips, random bytes, "interesting" integers and doubles
// written over 1/2/4/8-byte words in either byte order, byte insertions and
// deletions, truncations, copied blocks, dictionary tokens (libFuzzer's -dict
// format) and numbers in text replaced by edge values — drawn from a
// SplitMix64 stream seeded by S, the file's name and the mutation's number,
// so a run is the same on every machine and adding a seed file changes no
// other file's mutations.
//
// A finding (an exception other than InputError leaving the target, a crash,
// a sanitizer report or a timeout) stops the run with exit 1, says which file
// and mutation caused it and saves the input as <target>.crash in the working
// folder: `fuzz_<target> <target>.crash` (FILMCOLOR_FUZZ build) or
// `fuzz_replay_<target> --mutations 0 <target>.crash` reproduces it.
//
// --known-crashes-in libhdf5 (the HDF5 targets): a crash or timeout whose
// innermost frame outside the C and sanitizer runtimes is inside that library
// is a known defect of the library, not of our reader (HDF5 1.10.8 trusts some
// metadata of a damaged file; docs/validation.md, "Reliability"): it is
// counted, its input saved as <target>.known-crash, and the run goes on.
// The inputs run in a child process so that the run can go on after one.
#include <dlfcn.h>
#include <execinfo.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <string>
#include <system_error>
#include <typeinfo>
#include <vector>

#include "fuzz_target.h"

#if defined(__SANITIZE_ADDRESS__)
#define FILMCOLOR_REPLAY_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define FILMCOLOR_REPLAY_ASAN 1
#endif
#endif
#ifdef FILMCOLOR_REPLAY_ASAN
#include <sanitizer/common_interface_defs.h>
#endif

namespace {

using Bytes = std::vector<std::uint8_t>;

constexpr std::size_t kMaxInputBytes = std::size_t{1} << 20;

// ---------------------------------------------------------------------------
// The input being run, for the crash and timeout handlers (they only write()
// and open() buffers prepared beforehand, and walk the stack).

struct Current {
  const Bytes* input = nullptr;
  char label[512] = "";             // "FILE, mutation J"
  char crash_path[512] = "";        // where a finding's input is saved
  char known_path[512] = "";        // where a known upstream crash's input is saved
  char known_library[64] = "";      // --known-crashes-in: e.g. "libhdf5"
  char self[512] = "";              // this executable, as dladdr names it
} g_current;

// Exit status of a child that stopped at a known upstream crash (see main).
constexpr int kKnownCrashExit = 86;

void WriteText(int fd, const char* text) {
  if (write(fd, text, std::strlen(text)) < 0) return;
}

void SaveInput(const char* path) {
  const int fd = g_current.input ? open(path, O_WRONLY | O_CREAT | O_TRUNC, 0644) : -1;
  if (fd < 0) return;
  const ssize_t written = write(fd, g_current.input->data(), g_current.input->size());
  close(fd);
  if (written < 0) WriteText(2, " (the input could not be saved)");
}

void ReportFinding(const char* what) {
  WriteText(2, "\nfuzz_replay: ");
  WriteText(2, what);
  WriteText(2, " on ");
  WriteText(2, g_current.label);
  if (g_current.input) {
    SaveInput(g_current.crash_path);
    WriteText(2, "; input saved as ");
    WriteText(2, g_current.crash_path);
  }
  WriteText(2, "\n");
}

// True when the crash being handled lies in the --known-crashes-in library:
// the innermost stack frame outside this program (its handler, and with
// clang the statically linked sanitizer runtime), the C library, libgcc and
// gcc's sanitizer runtimes (memcpy, interceptors, the signal trampoline)
// belongs to it.  A crash in our code is never known: its stack leads out of
// the program only through main into the C library.  Not told apart: a crash
// in a callback of ours that the library called (the readers pass none that
// can fail), and a timeout in a loop of ours that spends its time in HDF5
// calls (the readers' loops over chunks and attributes are bounded by what
// the file stores).
bool CrashIsInKnownLibrary() {
  if (!g_current.known_library[0]) return false;
  void* frames[64];
  const int n = backtrace(frames, 64);
  const auto object = [&](int i) {
    Dl_info info{};
    return dladdr(frames[i], &info) && info.dli_fname ? info.dli_fname : "";
  };
  const auto runtime = [](const char* path) {
    const char* base = std::strrchr(path, '/');
    base = base ? base + 1 : path;
    for (const char* prefix : {"libc.so", "libgcc_s", "libasan", "libubsan", "ld-linux", "linux-vdso"})
      if (std::strncmp(base, prefix, std::strlen(prefix)) == 0) return true;
    return false;
  };
  int i = 0;
  while (i < n && (std::strcmp(object(i), g_current.self) == 0 || runtime(object(i)))) ++i;
  return i < n && std::strstr(object(i), g_current.known_library) != nullptr;
}

// A known upstream crash: noted, its input saved, the child ends so the
// parent can go on with the next input.
void EndIfKnownCrash(const char* what) {
  if (!CrashIsInKnownLibrary()) return;
  WriteText(2, "fuzz_replay: known crash inside ");
  WriteText(2, g_current.known_library);
  WriteText(2, " (");
  WriteText(2, what);
  WriteText(2, ") on ");
  WriteText(2, g_current.label);
  SaveInput(g_current.known_path);
  WriteText(2, "; input saved as ");
  WriteText(2, g_current.known_path);
  WriteText(2, "\n");
  _exit(kKnownCrashExit);
}

const char* SignalName(int sig) {
  switch (sig) {
    case SIGSEGV: return "SIGSEGV";
    case SIGBUS: return "SIGBUS";
    case SIGFPE: return "SIGFPE";
    case SIGILL: return "SIGILL";
    case SIGABRT: return "SIGABRT";
    case SIGALRM: return "timeout";
    default: return "signal";
  }
}

void OnFatalSignal(int sig) {
  if (sig != SIGABRT) EndIfKnownCrash(SignalName(sig));  // a timeout too: a loop inside the library
  ReportFinding(SignalName(sig));
  signal(sig, SIG_DFL);
  raise(sig == SIGALRM ? SIGABRT : sig);
}

#ifdef FILMCOLOR_REPLAY_ASAN
void OnSanitizerDeath() {
  EndIfKnownCrash("sanitizer report");
  ReportFinding("sanitizer report");
}
#endif

// In each child, before the first input.
void InstallHandlers() {
  void* warm_up[1];
  backtrace(warm_up, 1);  // loads libgcc's unwinder now, not inside a handler
  // Under AddressSanitizer its own handlers report crashes (with a stack);
  // the death callback then saves the input.
#ifdef FILMCOLOR_REPLAY_ASAN
  __sanitizer_set_death_callback(OnSanitizerDeath);
#else
  for (int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL}) signal(sig, OnFatalSignal);
  // A size taken from a file and believed becomes std::bad_alloc (a finding)
  // instead of swapping the machine.  (ASan reserves terabytes of address
  // space, so it bounds allocations itself: max_allocation_size_mb.)
  const rlim_t limit = rlim_t{4} << 30;
  const struct rlimit as_limit = {limit, limit};
  setrlimit(RLIMIT_AS, &as_limit);
#endif
  signal(SIGABRT, OnFatalSignal);
  signal(SIGALRM, OnFatalSignal);
}

// ---------------------------------------------------------------------------
// The mutator.

std::uint64_t Fnv1a64(const std::string& s) {
  std::uint64_t h = 14695981039346656037ull;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

// Edge values written over words: integers at the signed/unsigned limits and
// powers of two, and doubles (NaN, infinities, the largest, a denormal, -0).
const std::vector<std::uint64_t>& InterestingWords() {
  static const std::vector<std::uint64_t> words = [] {
    std::vector<std::uint64_t> w = {0,          1,           2,           0x7f,        0x80,       0xff,
                                    0x100,      0x7fff,      0x8000,      0xffff,      0x10000,    0x7fffffff,
                                    0x80000000, 0xffffffff,  0x100000000, 0x7fffffffffffffff,
                                    0x8000000000000000,      0xffffffffffffffff};
    for (double d : {std::nan(""), HUGE_VAL, -HUGE_VAL, 1e308, 4.9e-324, -0.0, 1e-300, -1.0, 0.5, 1e6}) {
      std::uint64_t bits = 0;
      std::memcpy(&bits, &d, sizeof bits);
      w.push_back(bits);
    }
    return w;
  }();
  return words;
}

// Numbers that replace a number in a text input.
const std::vector<std::string> kInterestingNumbers = {
    "0", "-0", "-1", "1e308", "-1e308", "1e-300", "nan", "NaN", "inf", "-inf", "4294967296", "2147483648",
    "-2147483649", "18446744073709551616", "99999999999999999999999", "1e999", "0x10", "1.", ".5", "1e", "+", "-"};

class Mutator {
 public:
  Mutator(std::uint64_t seed, const std::vector<std::string>& dict) : state_(seed), dict_(dict) {}

  Bytes Mutate(Bytes b) {
    const int edits = 1 + static_cast<int>(Below(4));
    for (int e = 0; e < edits; ++e) Edit(b);
    if (b.size() > kMaxInputBytes) b.resize(kMaxInputBytes);
    return b;
  }

 private:
  // SplitMix64 (Steele, Lea, Flood 2014, "Fast splittable pseudorandom number generators").
  std::uint64_t Next() {
    std::uint64_t z = (state_ += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  std::size_t Below(std::size_t n) { return n == 0 ? 0 : static_cast<std::size_t>(Next() % n); }
  std::uint8_t RandomByte() { return static_cast<std::uint8_t>(Next()); }

  void Insert(Bytes& b, std::size_t pos, const std::string& s) {
    b.insert(b.begin() + static_cast<std::ptrdiff_t>(pos), s.begin(), s.end());
  }

  void Edit(Bytes& b) {
    const std::size_t n = b.size();
    switch (Below(10)) {
      case 0:  // flip one bit
        if (n) b[Below(n)] ^= static_cast<std::uint8_t>(1u << Below(8));
        break;
      case 1:  // one random byte
        if (n) b[Below(n)] = RandomByte();
        break;
      case 2: {  // an interesting word of 1, 2, 4 or 8 bytes, little- or big-endian
        const std::size_t width = std::size_t{1} << Below(4);
        if (n < width) break;
        const std::uint64_t word = InterestingWords()[Below(InterestingWords().size())];
        const std::size_t pos = Below(n - width + 1);
        const bool big_endian = Next() & 1;
        for (std::size_t i = 0; i < width; ++i)
          b[pos + (big_endian ? width - 1 - i : i)] = static_cast<std::uint8_t>(word >> (8 * i));
        break;
      }
      case 3: {  // insert random bytes, or one byte repeated
        const std::size_t pos = Below(n + 1);
        const bool repeat = Next() & 1;
        const std::size_t count = 1 + Below(repeat ? 64 : 8);
        const std::uint8_t fill = RandomByte();
        Bytes inserted(count);
        for (std::uint8_t& c : inserted) c = repeat ? fill : RandomByte();
        b.insert(b.begin() + static_cast<std::ptrdiff_t>(pos), inserted.begin(), inserted.end());
        break;
      }
      case 4: {  // erase a run of bytes
        if (!n) break;
        const std::size_t pos = Below(n), count = 1 + Below(std::min<std::size_t>(16, n - pos));
        b.erase(b.begin() + static_cast<std::ptrdiff_t>(pos), b.begin() + static_cast<std::ptrdiff_t>(pos + count));
        break;
      }
      case 5:  // truncate
        b.resize(Below(n + 1));
        break;
      case 6: {  // copy a block over another place
        if (n < 2) break;
        const std::size_t from = Below(n), to = Below(n);
        const std::size_t count = 1 + Below(std::min<std::size_t>(64, std::min(n - from, n - to)));
        std::memmove(b.data() + to, b.data() + from, count);
        break;
      }
      case 7:  // insert a dictionary token
        if (!dict_.empty()) Insert(b, Below(n + 1), dict_[Below(dict_.size())]);
        break;
      case 8: {  // overwrite with a dictionary token
        if (dict_.empty()) break;
        const std::string& token = dict_[Below(dict_.size())];
        const std::size_t pos = Below(n + 1);
        b.resize(std::max(n, pos + token.size()));
        std::copy(token.begin(), token.end(), b.begin() + static_cast<std::ptrdiff_t>(pos));
        break;
      }
      case 9: {  // replace a run of digits (a number in a text file) by an edge value
        if (!n) break;
        std::size_t pos = Below(n);
        while (pos < n && !std::isdigit(b[pos])) ++pos;
        if (pos == n) break;
        std::size_t end = pos;
        while (end < n && (std::isdigit(b[end]) || b[end] == '.' || b[end] == 'e' || b[end] == '-')) ++end;
        b.erase(b.begin() + static_cast<std::ptrdiff_t>(pos), b.begin() + static_cast<std::ptrdiff_t>(end));
        Insert(b, pos, kInterestingNumbers[Below(kInterestingNumbers.size())]);
        break;
      }
    }
  }

  std::uint64_t state_;
  const std::vector<std::string>& dict_;
};

// ---------------------------------------------------------------------------
// Files.

Bytes ReadBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    std::cerr << "fuzz_replay: cannot read " << path << "\n";
    std::exit(2);
  }
  return Bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// libFuzzer's dictionary format: one "token" per line (\\, \" and \xNN
// escapes); other text on the line, blank lines and # comments are ignored.
std::vector<std::string> ReadDictionary(const std::filesystem::path& path) {
  std::vector<std::string> tokens;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    const std::size_t open = line.find('"'), close = line.rfind('"');
    if (line.empty() || line[0] == '#' || open == std::string::npos || close <= open) continue;
    std::string token;
    for (std::size_t i = open + 1; i < close; ++i) {
      if (line[i] != '\\' || i + 1 >= close) {
        token += line[i];
      } else if (line[i + 1] == 'x' && i + 3 < close) {
        token += static_cast<char>(std::stoi(line.substr(i + 2, 2), nullptr, 16));
        i += 3;
      } else {
        token += line[++i];
      }
    }
    tokens.push_back(token);
  }
  return tokens;
}

std::vector<std::filesystem::path> CorpusFiles(const std::vector<std::string>& paths) {
  std::vector<std::filesystem::path> files;
  for (const std::string& p : paths) {
    if (!std::filesystem::is_directory(p)) {
      files.emplace_back(p);
      continue;
    }
    std::vector<std::filesystem::path> in_dir;
    for (const auto& entry : std::filesystem::directory_iterator(p))
      if (entry.is_regular_file()) in_dir.push_back(entry.path());
    std::sort(in_dir.begin(), in_dir.end());
    files.insert(files.end(), in_dir.begin(), in_dir.end());
  }
  return files;
}

// Runs the target on one input; a finding ends the process.
void RunOne(const Bytes& input, const std::string& label, unsigned timeout_s) {
  g_current.input = &input;
  std::snprintf(g_current.label, sizeof g_current.label, "%s", label.c_str());
  alarm(timeout_s);
  try {
    LLVMFuzzerTestOneInput(input.data(), input.size());
  } catch (const std::exception& e) {
    const std::string what = std::string("uncaught ") + typeid(e).name() + " (" + e.what() + ")";
    ReportFinding(what.c_str());
    std::exit(1);
  } catch (...) {
    ReportFinding("uncaught exception of unknown type");
    std::exit(1);
  }
  alarm(0);
}

// The inputs, numbered: input k·(mutations + 1) is corpus file k itself, the
// next `mutations` its mutations 0, 1, ...
struct Inputs {
  std::vector<std::filesystem::path> files;
  std::vector<Bytes> seeds;
  std::size_t mutations = 0;
  std::uint64_t seed = 1;
  std::vector<std::string> dict;

  std::size_t size() const { return files.size() * (mutations + 1); }
  void Run(std::size_t index, unsigned timeout_s) const {
    const std::size_t k = index / (mutations + 1), j = index % (mutations + 1);
    if (j == 0) return RunOne(seeds[k], files[k].string(), timeout_s);
    Mutator mutator(seed ^ Fnv1a64(files[k].filename().string()) ^ (0x9e3779b97f4a7c15ull * j), dict);
    RunOne(mutator.Mutate(seeds[k]), files[k].string() + ", mutation " + std::to_string(j - 1), timeout_s);
  }
};

// What a child tells the parent before each input (and once at its end:
// index = the number of inputs).
struct Progress {
  std::uint64_t index, refused;
};

// The child: runs inputs from `first` on, reporting progress on `fd`.
[[noreturn]] void RunChild(const Inputs& inputs, std::size_t first, unsigned timeout_s, int fd) {
  InstallHandlers();
  for (std::size_t i = first; i <= inputs.size(); ++i) {
    const Progress p{i, filmcolor_fuzz::refused_inputs};
    if (write(fd, &p, sizeof p) != static_cast<ssize_t>(sizeof p)) std::exit(2);
    if (i < inputs.size()) inputs.Run(i, timeout_s);
  }
  std::exit(0);  // not _exit: leak checks and the scratch folder's removal run
}

[[noreturn]] void Usage(const char* program) {
  std::cerr << "usage: " << program
            << " [--mutations N] [--seed S] [--dict FILE] [--timeout SECONDS] [--known-crashes-in LIBRARY] PATH...\n";
  std::exit(2);
}

}  // namespace

// The inputs run in a child process; the parent starts another from the next
// input only when a child stopped at a crash inside the --known-crashes-in
// library (CrashIsInKnownLibrary), and counts those crashes.
int main(int argc, char** argv) {
  Inputs inputs;
  inputs.mutations = 100;
  unsigned timeout_s = 60;
  std::string known_library;
  std::vector<std::string> paths;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const bool has_value = i + 1 < argc;
    if (arg == "--mutations" && has_value) inputs.mutations = std::stoul(argv[++i]);
    else if (arg == "--seed" && has_value) inputs.seed = std::stoull(argv[++i]);
    else if (arg == "--timeout" && has_value) timeout_s = static_cast<unsigned>(std::stoul(argv[++i]));
    else if (arg == "--dict" && has_value) inputs.dict = ReadDictionary(argv[++i]);
    else if (arg == "--known-crashes-in" && has_value) known_library = argv[++i];
    else if (!arg.empty() && arg[0] == '-') Usage(argv[0]);
    else paths.push_back(arg);
  }
  inputs.files = CorpusFiles(paths);
  if (inputs.files.empty()) Usage(argv[0]);
  for (const std::filesystem::path& file : inputs.files) inputs.seeds.push_back(ReadBytes(file));

  const std::string target = std::filesystem::path(argv[0]).filename().string();
  std::snprintf(g_current.crash_path, sizeof g_current.crash_path, "%s.crash", target.c_str());
  std::snprintf(g_current.known_path, sizeof g_current.known_path, "%s.known-crash", target.c_str());
  std::snprintf(g_current.known_library, sizeof g_current.known_library, "%s", known_library.c_str());
  Dl_info self{};
  if (dladdr(reinterpret_cast<void*>(&RunOne), &self) && self.dli_fname)
    std::snprintf(g_current.self, sizeof g_current.self, "%s", self.dli_fname);

  const auto start = std::chrono::steady_clock::now();
  std::size_t next = 0, refused = 0, known_crashes = 0;
  while (true) {
    int fds[2];
    if (pipe(fds) != 0) return 2;
    std::cout.flush();
    const pid_t child = fork();
    if (child < 0) return 2;
    if (child == 0) {
      close(fds[0]);
      RunChild(inputs, next, timeout_s, fds[1]);
    }
    close(fds[1]);
    Progress last{next, 0}, p{};
    while (read(fds[0], &p, sizeof p) == static_cast<ssize_t>(sizeof p)) last = p;
    close(fds[0]);
    int status = 0;
    waitpid(child, &status, 0);
    std::error_code ec;  // a crashed child leaves its scratch folder (fuzz_target.h)
    std::filesystem::remove_all(std::filesystem::temp_directory_path() / ("filmcolor_fuzz_" + std::to_string(child)), ec);
    refused += last.refused;
    if (WIFEXITED(status) && WEXITSTATUS(status) == 0 && last.index == inputs.size()) break;
    if (!(WIFEXITED(status) && WEXITSTATUS(status) == kKnownCrashExit)) {
      std::cerr << target << ": finding (see above); child "
                << (WIFSIGNALED(status) ? "killed by signal " + std::to_string(WTERMSIG(status))
                                        : "exit status " + std::to_string(WEXITSTATUS(status)))
                << " at input " << last.index << " of " << inputs.size() << "\n";
      return 1;
    }
    ++known_crashes;
    next = last.index + 1;
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cout << target << ": " << inputs.files.size() << " corpus files, " << inputs.size() << " inputs (" << refused
            << " refused, " << inputs.size() - refused - known_crashes << " accepted";
  if (!known_library.empty())
    std::cout << ", " << known_crashes << " known crashes inside " << known_library << ", not counted as findings";
  std::cout << "), no finding, " << seconds << " s\n";
  return 0;
}
