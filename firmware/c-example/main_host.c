/* The C example on the host (built with `cc` by host-tests). */
#include <stdio.h>

#include "flight.h"

int main(void) {
    int code = glider_c_flight();
    if (code == 0) printf("DONE\n");
    fflush(stdout);
    return code;
}
