#!/usr/bin/env bash
# The round trip of one cache line between two threads (ns), to tell which phase a VM is in
# before timing 2-thread runs. On the 2-core AMD EPYC VM of docs/performance.md (session 20):
# 335-375 ns while the 10 x 10 tiles took 0.86-0.90 s at 2 threads, 121-123 ns while they took
# 0.75 s; the fastest 2-thread runs (0.63 s) came in windows it did not measure. The slower the
# round trip, the less a second thread gains: every step moves the spheres near the workers'
# boundaries between the cores.
#
#   scripts/core-latency.sh [ROUNDS=200000]
set -euo pipefail
rounds=${1:-200000}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
cat > "$dir/pingpong.c" <<'C'
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static _Atomic long flag = 0;
static long rounds;
static void *other(void *arg) {
  (void)arg;
  for (long i = 0; i < rounds; i++) {
    while (atomic_load(&flag) != 2 * i + 1) {}
    atomic_store(&flag, 2 * i + 2);
  }
  return 0;
}
int main(int argc, char **argv) {
  rounds = argc > 1 ? atol(argv[1]) : 200000;
  pthread_t t;
  pthread_create(&t, 0, other, 0);
  struct timespec a, b;
  clock_gettime(CLOCK_MONOTONIC, &a);
  for (long i = 0; i < rounds; i++) {
    while (atomic_load(&flag) != 2 * i) {}
    atomic_store(&flag, 2 * i + 1);
  }
  pthread_join(t, 0);
  clock_gettime(CLOCK_MONOTONIC, &b);
  printf("cache-line round trip between two threads: %.0f ns\n",
         ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / rounds);
  return 0;
}
C
cc -O2 -pthread "$dir/pingpong.c" -o "$dir/pingpong"
"$dir/pingpong" "$rounds"
