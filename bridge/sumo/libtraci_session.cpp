// SumoSession over libtraci: SUMO as a child process on a loopback TCP port.
#include <libsumo/libtraci.h>
#define SUMO_API libtraci
#define SESSION_FACTORY make_libtraci_session
#include "bridge/sumo/sumo_backend.inc"
