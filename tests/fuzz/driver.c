/* driver.c - every contract of contract.h on deterministic inputs, for the sanitizer builds
 * (gcc and clang, -fsanitize=address,undefined -fno-sanitize-recover=all): argv[1] inputs per
 * family from a xorshift generator, then every file named on the command line (the seed corpus)
 * through every family. Prints "<family> <inputs> <accepted>" per family; exit 0 when every contract holds. */
#include "contract.h"

static uint64_t rng = 0x9E3779B97F4A7C15u;

static uint8_t next_byte(void)
{
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return (uint8_t)(rng >> 24);
}

int main(int argc, char **argv)
{
    static uint8_t buffer[4096];
    long runs = argc > 1 ? atol(argv[1]) : 1000;
    int f, a;
    for (f = 0; f < N_FAMILIES; ++f) {
        long r, count = 0;
        accepted = 0;
        for (r = 0; r < runs; ++r) {
            source s;
            size_t i, size = (size_t)(next_byte() % 8 == 0 ? next_byte() : 64 + next_byte() * 8) % sizeof buffer;
            uint8_t bias = next_byte();
            for (i = 0; i < size; ++i) {
                uint8_t b = next_byte();
                /* half of the inputs: only moderate numbers (every byte >= 64, so every mode byte
                 * selects a moderate number), a quarter mostly moderate, a quarter raw */
                buffer[i] = bias < 128 ? (uint8_t)(b | 64) : bias < 192 && b < 40 ? (uint8_t)(b + 60) : b;
            }
            s.data = buffer;
            s.size = size;
            s.pos = 0;
            families[f].check(&s);
            ++count;
        }
        for (a = 2; a < argc; ++a) {
            FILE *file = fopen(argv[a], "rb");
            source s;
            if (file == 0) {
                fprintf(stderr, "cannot open %s\n", argv[a]);
                return 2;
            }
            s.size = fread(buffer, 1, sizeof buffer, file);
            fclose(file);
            s.data = buffer;
            s.pos = 0;
            families[f].check(&s);
            ++count;
        }
        printf("%s %ld %ld\n", families[f].name, count, accepted);
    }
    return 0;
}
