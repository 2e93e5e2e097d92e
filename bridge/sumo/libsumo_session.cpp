// SumoSession over libsumo: SUMO embedded in this process.
#define USE_LIBSUMO 1
#include <libsumo/libsumo.h>
#define SUMO_API libsumo
#define SESSION_FACTORY make_libsumo_session
#include "bridge/sumo/sumo_backend.inc"
