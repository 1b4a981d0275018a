// Configure-time probe (CMakeLists.txt, FLEETMPC_ARCH=auto): exits 0 when the build host runs
// x86-64-v3 code (AVX2, FMA, BMI2, ...), so that -march=x86-64-v3 is safe for binaries built here.
int main() {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  __builtin_cpu_init();
  return __builtin_cpu_supports("x86-64-v3") ? 0 : 1;
#else
  return 1;
#endif
}
