/* spin(seconds): burn this thread's CPU time for `seconds` (CLOCK_THREAD_CPUTIME_ID), so that being preempted
   does not shorten the work. Called through ctypes, which releases the GIL, as onnxruntime's run does. */
#include <time.h>
static double now(void) { struct timespec t; clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
void spin(double seconds) { double end = now() + seconds; volatile double x = 0; while (now() < end) { for (int i = 0; i < 200; i++) x += i; } }
