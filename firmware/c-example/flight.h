/* The closed-loop flight of firmware/c-example (flight.c). */
#ifndef GLIDER_C_EXAMPLE_FLIGHT_H
#define GLIDER_C_EXAMPLE_FLIGHT_H
/* Flies the embedded policy and prints the records; 0 on success, 2 if the
 * policy is rejected, 3 if the plant or the controller refuses. */
int glider_c_flight(void);
/* The embedded policy blob. */
#include <stddef.h>
#include <stdint.h>
void glider_c_blob(const uint8_t **blob, size_t *len);
#endif
