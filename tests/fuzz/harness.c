/* harness.c - a libFuzzer harness of one entry point family (contract.h). Build (tests/fuzz/README
 * in the top-level README, section "Fuzzing"):
 *   clang -fsanitize=fuzzer,address,undefined -DAM_FUZZ_FAMILY=3 ... harness.c <generated C> <c_runtime>
 * AM_FUZZ_FAMILY is the index into families[] (0 prepare .. 6 plant, 7 step with AM_LOOP_HEADER).
 */
#include "contract.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    source s;
    s.data = data;
    s.size = size;
    s.pos = 0;
    families[AM_FUZZ_FAMILY].check(&s);
    return 0;
}
