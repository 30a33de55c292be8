/* The C test of the generated modules' C ABI: reads the host twin's ANS
 * lines (module, index, state bits) from standard input, calls
 * NAME_control through the headers that `mpcgen build --c-header` writes,
 * and prints the same lines with its own answers (without the region),
 * for scripts/firmware-check.sh to compare with the Rust module's.
 *
 * modules.h (written by the script) includes every NAME.h and defines
 * MODULES(X) as X(name) for each module. Exit status 1 on a line it
 * cannot read or a return code outside the header's. */
#include <inttypes.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "modules.h"

/* Longest input line: 64 states of 16 hex digits and the rest. */
#define LINE_MAX_BYTES 4096

static void from_bits(void *dst, size_t size, uint64_t bits) {
    if (size == 4) {
        uint32_t b = (uint32_t)bits;
        memcpy(dst, &b, 4);
    } else {
        memcpy(dst, &bits, 8);
    }
}

static uint64_t to_bits(const void *src, size_t size) {
    if (size == 4) {
        uint32_t b;
        memcpy(&b, src, 4);
        return b;
    }
    uint64_t b;
    memcpy(&b, src, 8);
    return b;
}

static void print_bits(uint64_t bits, size_t size) {
    if (size == 4) {
        printf(" %08" PRIx64, bits);
    } else {
        printf(" %016" PRIx64, bits);
    }
}

/* Runs module `name` on the state tokens that follow in strtok's line. */
#define RUN(name)                                                          \
    if (strcmp(module, #name) == 0) {                                      \
        name##_real x[name##_N_X];                                         \
        name##_real u[name##_N_U];                                         \
        printf("ANS %s %s", module, index);                                \
        for (int j = 0; j < name##_N_X; j++) {                             \
            char *tok = strtok(NULL, " \n");                               \
            if (tok == NULL) {                                             \
                fprintf(stderr, "check: short line for %s\n", module);     \
                return 1;                                                  \
            }                                                              \
            uint64_t bits = strtoull(tok, NULL, 16);                       \
            from_bits(&x[j], sizeof x[j], bits);                           \
            print_bits(to_bits(&x[j], sizeof x[j]), sizeof x[j]);          \
        }                                                                  \
        int32_t rc = name##_control(x, u);                                 \
        printf(" ->");                                                     \
        if (rc == name##_OK) {                                             \
            for (int i = 0; i < name##_N_U; i++) {                         \
                print_bits(to_bits(&u[i], sizeof u[i]), sizeof u[i]);      \
            }                                                              \
        } else if (rc == name##_NO_INPUT) {                                \
            printf(" none");                                               \
        } else {                                                           \
            fprintf(stderr, "check: %s returned %d\n", module, (int)rc);  \
            return 1;                                                      \
        }                                                                  \
        printf("\n");                                                      \
        continue;                                                          \
    }

int main(void) {
    char line[LINE_MAX_BYTES];
    while (fgets(line, sizeof line, stdin) != NULL) {
        char *tag = strtok(line, " \n");
        if (tag == NULL || strcmp(tag, "ANS") != 0) {
            continue;
        }
        char *module = strtok(NULL, " \n");
        char *index = strtok(NULL, " \n");
        if (module == NULL || index == NULL) {
            fprintf(stderr, "check: malformed line\n");
            return 1;
        }
        MODULES(RUN)
        fprintf(stderr, "check: unknown module %s\n", module);
        return 1;
    }
    return 0;
}
