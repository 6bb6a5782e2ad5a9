/* The closed-loop flight of firmware/c-example (flight.c). */
#ifndef GLIDER_C_EXAMPLE_FLIGHT_H
#define GLIDER_C_EXAMPLE_FLIGHT_H
/* Flies the embedded policy and prints the records; 0 on success, 2 if the
 * policy is rejected, 3 if the plant or the controller refuses. */
int glider_c_flight(void);
#endif
