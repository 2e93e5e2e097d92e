/* A constant-velocity predictor in plain C, outside intentloop: everything it
 * knows comes from bridge/dds/DDS.md and wire.idl. It answers every Scene with
 * one mode per target (the velocity at t held for 8 s, probability 1) until
 * SIGINT or SIGTERM. Usage: cv_predictor [DOMAIN_ID [SECURITY_DIR | --insecure]]
 *
 * Like every intentloop participant it keeps DDS on loopback: interface lo,
 * no multicast, the one peer 127.0.0.1; and it joins with DDS Security, showing
 * the predictor's certificate from SECURITY_DIR (default: the folder named by
 * $INTENTLOOP_DDS_SECURITY_DIR), made by intentloop (bridge/dds/DDS.md,
 * "Security"). --insecure joins without: only a node run with --dds-insecure
 * will talk to it. */
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <dds/dds.h>

#include "wire.h"

#define HISTORY 11
#define FUTURE 80
#define STEP_S 0.1

static volatile sig_atomic_t stop = 0;
static void on_signal(int sig) { (void)sig; stop = 1; }

static const char *kLoopback =
    "<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
    "<MaxAutoParticipantIndex>60</MaxAutoParticipantIndex><Peers><Peer Address=\"127.0.0.1\"/></Peers></Discovery>"
    "</Domain></CycloneDDS>";

/* Cyclone's security plugins as Debian's libddsc0debian installs them. */
#define PLUGINS "/usr/lib/x86_64-linux-gnu/libddsc0debian/"

static void set_file(dds_qos_t *qos, const char *property, const char *dir, const char *file) {
  char uri[4096];
  snprintf(uri, sizeof uri, "file:%s/%s", dir, file);
  dds_qset_prop(qos, property, uri);
}

/* DDS Security's participant properties: the plugins, the CA, the predictor's
 * certificate and key, and the signed governance and permissions. */
static void secure(dds_qos_t *qos, const char *dir) {
  dds_qset_prop(qos, "dds.sec.auth.library.path", PLUGINS "libdds_security_auth.so");
  dds_qset_prop(qos, "dds.sec.auth.library.init", "init_authentication");
  dds_qset_prop(qos, "dds.sec.auth.library.finalize", "finalize_authentication");
  dds_qset_prop(qos, "dds.sec.crypto.library.path", PLUGINS "libdds_security_crypto.so");
  dds_qset_prop(qos, "dds.sec.crypto.library.init", "init_crypto");
  dds_qset_prop(qos, "dds.sec.crypto.library.finalize", "finalize_crypto");
  dds_qset_prop(qos, "dds.sec.access.library.path", PLUGINS "libdds_security_ac.so");
  dds_qset_prop(qos, "dds.sec.access.library.init", "init_access_control");
  dds_qset_prop(qos, "dds.sec.access.library.finalize", "finalize_access_control");
  set_file(qos, "dds.sec.auth.identity_ca", dir, "ca_cert.pem");
  set_file(qos, "dds.sec.auth.identity_certificate", dir, "predictor_cert.pem");
  set_file(qos, "dds.sec.auth.private_key", dir, "predictor_key.pem");
  set_file(qos, "dds.sec.access.permissions_ca", dir, "ca_cert.pem");
  set_file(qos, "dds.sec.access.governance", dir, "governance.p7s");
  set_file(qos, "dds.sec.access.permissions", dir, "permissions.p7s");
}

static void fail(const char *what, dds_return_t rc) {
  fprintf(stderr, "cv_predictor: %s: %s\n", what, dds_strretcode(rc));
  exit(1);
}

/* Every target: x(t+k dt) = x(t) + k dt v (cos h, sin h), as DDS.md's frames say. */
static void answer(dds_entity_t writer, const intentloop_msg_Scene *s) {
  const uint32_t n = s->targets._length;
  if (s->x_m._length != s->agent_ids._length * HISTORY) {
    fprintf(stderr, "cv_predictor: step %llu: x_m has the wrong length, skipped\n", (unsigned long long)s->step);
    return;
  }
  intentloop_msg_Predictions p;
  memset(&p, 0, sizeof p);
  uint8_t *count = calloc(n + 1, 1), *none = calloc(n + 1, 1), *fallback = calloc(n + 1, 1);
  uint32_t *begin = calloc(n + 1, sizeof *begin), *points = calloc(n + 1, sizeof *points);
  /* One mode per target, packed: target j's mode is mode j of the message. */
  double *xy = calloc((size_t)n * FUTURE * 2 + 1, sizeof *xy), *prob = calloc((size_t)n + 1, sizeof *prob);
  for (uint32_t j = 0; j < n; ++j) {
    const uint32_t a = s->targets._buffer[j], now = a * HISTORY + HISTORY - 1;
    const double h = s->heading_rad._buffer[now], v = s->speed_mps._buffer[now];
    double x = s->x_m._buffer[now], y = s->y_m._buffer[now];
    for (int k = 0; k < FUTURE; ++k) {
      x += v * STEP_S * cos(h);
      y += v * STEP_S * sin(h);
      xy[((size_t)j * FUTURE + (size_t)k) * 2] = x;
      xy[((size_t)j * FUTURE + (size_t)k) * 2 + 1] = y;
    }
    count[j] = 1;
    prob[j] = 1.0;
    none[j] = 255; /* no intention points */
  }
#define SEQ(field, buffer, length) p.field._buffer = buffer, p.field._length = p.field._maximum = (length), p.field._release = false
  p.run_id = s->run_id;
  p.step = s->step;
  p.predictor = "cv";
  SEQ(targets, s->targets._buffer, n);
  SEQ(mode_count, count, n);
  SEQ(xy_m, xy, n * FUTURE * 2);
  SEQ(probability, prob, n);
  SEQ(intent_mode_requested, none, n);
  SEQ(intent_mode_used, none, n);
  SEQ(fallback, fallback, n);
  SEQ(intent_begin, begin, n);
  SEQ(intent_count, points, n);
  const dds_return_t rc = dds_write(writer, &p);
  if (rc < 0) fail("write Predictions", rc);
  free(count), free(none), free(fallback), free(begin), free(points), free(xy), free(prob);
}

int main(int argc, char **argv) {
  const dds_domainid_t domain = argc > 1 ? (dds_domainid_t)atoi(argv[1]) : 0;
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  const dds_entity_t d = dds_create_domain(domain, kLoopback);
  if (d < 0) fail("create the domain", d);
  const char *security = argc > 2 ? argv[2] : getenv("INTENTLOOP_DDS_SECURITY_DIR");
  if (security == NULL || *security == '\0') {
    fprintf(stderr, "cv_predictor: give the DDS Security folder (argument or INTENTLOOP_DDS_SECURITY_DIR), or --insecure\n");
    return 2;
  }
  dds_qos_t *pqos = dds_create_qos();
  if (strcmp(security, "--insecure") != 0) secure(pqos, security);
  const dds_entity_t participant = dds_create_participant(domain, pqos, NULL);
  dds_delete_qos(pqos);
  if (participant < 0) fail("create a participant", participant);
  dds_qos_t *qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 1);
  const dds_entity_t scene_topic = dds_create_topic(participant, &intentloop_msg_Scene_desc, "intentloop_scene", qos, NULL);
  const dds_entity_t answer_topic = dds_create_topic(participant, &intentloop_msg_Predictions_desc, "intentloop_predictions", qos, NULL);
  const dds_entity_t scenes = dds_create_reader(participant, scene_topic, qos, NULL);
  const dds_entity_t answers = dds_create_writer(participant, answer_topic, qos, NULL);
  if (scenes < 0 || answers < 0) fail("create the endpoints", scenes < 0 ? scenes : answers);
  dds_delete_qos(qos);
  const dds_entity_t waitset = dds_create_waitset(participant);
  const dds_entity_t readable = dds_create_readcondition(scenes, DDS_ANY_STATE);
  dds_waitset_attach(waitset, readable, readable);
  unsigned long served = 0;
  while (!stop) {
    dds_waitset_wait(waitset, NULL, 0, DDS_MSECS(100));
    void *samples[1] = {NULL};
    dds_sample_info_t info;
    while (dds_take(scenes, samples, &info, 1, 1) > 0) {
      if (info.valid_data) {
        answer(answers, samples[0]);
        ++served;
      }
      dds_return_loan(scenes, samples, 1);
      samples[0] = NULL;
    }
  }
  printf("cv_predictor: answered %lu scenes\n", served);
  dds_delete(d);
  return 0;
}
