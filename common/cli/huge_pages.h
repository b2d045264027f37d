// Transparent huge pages for the heap of a program (docs/performance.md,
// "Huge pages").
//
// The tables and the per-node arrays are tens of MB that every run allocates
// and touches once.  With the kernel's default 4 KiB pages each first touch
// is a page fault, and on the 2-core virtual machine of the benchmarks those
// faults were 12–14 % of all samples of `lutgen table` and of
// `invert --search certified` (perf).  With 2 MiB pages (glibc's tunable
// glibc.malloc.hugetlb=1, which makes malloc madvise(MADV_HUGEPAGE) the memory
// it maps) the same runs took 0.46 s instead of 0.65 s (lutgen, paper-sized
// table), 1.58 s instead of 1.96 s (invert --mode free) and 1.07 s instead of
// 1.42 s (paper mode); bench/results/end_to_end.md has the rows.
//
// glibc reads its tunables only when a process starts, so the tunable must be
// in GLIBC_TUNABLES before the program does.  `lutgen` and `invert` are
// launchers (common/cli/launcher_main.cpp, linked with nothing but libc) that
// add it and execute the program proper, `lutgen-core` and `invert-core` in
// the same folder: a start of the programs' 64 shared libraries costs 25 ms on
// the benchmark machine, and the first design, re-executing the program from
// its own main, paid it twice.  The benchmarks still re-execute themselves
// (UseTransparentHugePages), where a start does not count.  The tunable is not
// added when:
//   - FILMCOLOR_HUGE_PAGES=0 is set (the opt-out),
//   - GLIBC_TUNABLES already names glibc.malloc.hugetlb (the user's choice,
//     or the re-executed process itself),
//   - the kernel's THP mode is not "madvise" ("always" needs no advice,
//     "never" or no THP support cannot use it),
//   - the build has a sanitizer (its allocator is not glibc's).
// If a re-exec fails the program simply carries on with ordinary pages.
#pragma once

#include <optional>
#include <string>
#include <string_view>

namespace filmcolor {

// The decision above, on its inputs: the value of FILMCOLOR_HUGE_PAGES and of
// GLIBC_TUNABLES (nullptr: unset), the kernel's THP mode ("madvise", …) and
// whether the build has a sanitizer.  Returns the GLIBC_TUNABLES value to
// re-execute with (the previous tunables, then glibc.malloc.hugetlb=1), or
// nullopt when the program should run as it is.
std::optional<std::string> HugePageTunables(const char* opt_out, const char* tunables, std::string_view thp_mode,
                                            bool sanitized);

// The kernel's THP mode, the bracketed word of
// /sys/kernel/mm/transparent_hugepage/enabled ("" when there is none).
std::string TransparentHugePageMode();

// Whether this build has a sanitizer (ASan, TSan, MSan).
bool BuiltWithSanitizer();

// The GLIBC_TUNABLES value this process should start a program with
// (HugePageTunables on this environment, kernel and build), or nullopt.
std::optional<std::string> HugePageTunablesHere();

// Re-executes the running program with glibc.malloc.hugetlb=1 when it helps
// (see above); returns only when it does not.  Call first thing in main.
void UseTransparentHugePages(char** argv);

// Executes `program` with `argv` (argv[0] kept), with glibc.malloc.hugetlb=1
// added to its GLIBC_TUNABLES when it helps.  Returns only when the exec
// failed, with errno set.
void ExecWithTransparentHugePages(const char* program, char** argv);

}  // namespace filmcolor
