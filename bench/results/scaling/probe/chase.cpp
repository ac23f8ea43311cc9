// Random pointer chase: ns per dependent load against working-set size, 4 KiB pages vs THP.
#include <sys/mman.h>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstdint>
#include <random>
#include <vector>
#include <algorithm>
#include <ctime>
static std::chrono::duration<double> cpu_now() { timespec t; clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t); return std::chrono::duration<double>(t.tv_sec + 1e-9 * t.tv_nsec); }
int main(int argc, char** argv) {
  const bool huge = argc > 1 && argv[1][0] == 'h';
  for (size_t mb : {1, 2, 4, 8, 16, 24, 32, 48, 64, 96, 128, 256, 512, 1024}) {
    size_t bytes = mb << 20, n = bytes / 64;
    size_t map = bytes + (2 << 20);
    char* raw = (char*)mmap(nullptr, map, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    char* base = (char*)(((uintptr_t)raw + (2 << 20) - 1) & ~uintptr_t((2 << 20) - 1));
    madvise(base, bytes, huge ? MADV_HUGEPAGE : MADV_NOHUGEPAGE);
    std::vector<uint32_t> order(n);
    for (size_t k = 0; k < n; ++k) order[k] = k;
    std::shuffle(order.begin(), order.end(), std::mt19937_64(1));
    for (size_t k = 0; k < n; ++k) *(char**)(base + 64 * size_t(order[k])) = base + 64 * size_t(order[(k + 1) % n]);
    char* p = base + 64 * size_t(order[0]);
    const long steps = 20000000;
    for (long s = 0; s < n; ++s) p = *(char**)p;
    auto t0 = cpu_now();
    for (long s = 0; s < steps; ++s) p = *(char**)p;
    auto t1 = cpu_now();
    printf("%s %5zu MB %6.1f ns/load %p\n", huge ? "thp" : "4k ", mb,
           1e9 * (t1 - t0).count() / steps, (void*)p);
    munmap(raw, map);
  }
}
