/* An independent DDS peer on Cyclone DDS (C API) for the security tests: security comes from the
 * Cyclone configuration in CYCLONEDDS_URI (or none). Prints one line of key=value results.
 *   secure_peer read NS SECONDS    reads rt<NS>/joint_states; counts samples and the topics of NS it discovers
 *   secure_peer write NS SECONDS   writes rt<NS>/valve_command (u = 5 V) at 100 Hz */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "dds/dds.h"
#include "peer.h"

static dds_guid_t self_guid;
static int count_topics(dds_entity_t rd, const char *prefix, char *names, size_t cap) {
  void *samples[64] = {0};
  dds_sample_info_t infos[64];
  int total = 0;
  dds_return_t n;
  while ((n = dds_take(rd, samples, infos, 64, 64)) > 0) {
    for (int i = 0; i < n; i++) {
      if (!infos[i].valid_data) continue;
      const dds_builtintopic_endpoint_t *ep = samples[i];
      if (memcmp(ep->participant_key.v, self_guid.v, 12) == 0) continue;
      if (ep->topic_name && strncmp(ep->topic_name, prefix, strlen(prefix)) == 0) {
        total++;
        if (strlen(names) + strlen(ep->topic_name) + 2 < cap) {
          strcat(names, ep->topic_name);
          strcat(names, ",");
        }
      }
    }
    dds_return_loan(rd, samples, n);
  }
  return total;
}

int main(int argc, char **argv) {
  if (argc != 4) { fprintf(stderr, "usage: %s read|write NS SECONDS\n", argv[0]); return 2; }
  const char *mode = argv[1], *ns = argv[2];
  double seconds = atof(argv[3]);
  dds_entity_t pp = dds_create_participant(DDS_DOMAIN_DEFAULT, NULL, NULL);
  if (pp < 0) { printf("participant=refused reason=%s\n", dds_strretcode(-pp)); return 3; }
  dds_get_guid(pp, &self_guid);
  char prefix[256], topic_name[256], names[8192] = "";
  snprintf(prefix, sizeof prefix, "rt%s/", ns);
  dds_entity_t pubs = dds_create_reader(pp, DDS_BUILTIN_TOPIC_DCPSPUBLICATION, NULL, NULL);
  dds_entity_t subs = dds_create_reader(pp, DDS_BUILTIN_TOPIC_DCPSSUBSCRIPTION, NULL, NULL);
  int discovered = 0;
  long received = 0, published = 0;
  dds_entity_t rd = 0, wr = 0;
  dds_qos_t *qos = dds_create_qos();
  if (strcmp(mode, "read") == 0) {
    snprintf(topic_name, sizeof topic_name, "rt%s/joint_states", ns);
    dds_entity_t tp = dds_create_topic(pp, &sensor_msgs_msg_dds__JointState__desc, topic_name, NULL, NULL);
    dds_qset_reliability(qos, DDS_RELIABILITY_BEST_EFFORT, 0);
    rd = tp < 0 ? tp : dds_create_reader(pp, tp, qos, NULL);
    if (rd < 0) { printf("reader=refused reason=%s\n", dds_strretcode(-rd)); return 4; }
  } else {
    snprintf(topic_name, sizeof topic_name, "rt%s/valve_command", ns);
    dds_entity_t tp = dds_create_topic(pp, &limbact_interfaces_msg_dds__ValveCommand__desc, topic_name, NULL, NULL);
    dds_qset_reliability(qos, DDS_RELIABILITY_BEST_EFFORT, 0);
    wr = tp < 0 ? tp : dds_create_writer(pp, tp, qos, NULL);
    if (wr < 0) { printf("writer=refused reason=%s\n", dds_strretcode(-wr)); return 4; }
  }
  dds_time_t end = dds_time() + (dds_duration_t)(seconds * 1e9);
  while (dds_time() < end) {
    discovered += count_topics(pubs, prefix, names, sizeof names);
    discovered += count_topics(subs, prefix, names, sizeof names);
    if (rd > 0) {
      void *s[16] = {0};
      dds_sample_info_t info[16];
      dds_return_t n = dds_take(rd, s, info, 16, 16);
      for (int i = 0; i < n; i++) if (info[i].valid_data) received++;
      if (n > 0) dds_return_loan(rd, s, n);
    } else {
      limbact_interfaces_msg_dds__ValveCommand_ cmd;
      memset(&cmd, 0, sizeof cmd);
      dds_time_t now = dds_time();
      cmd.header.stamp.sec = (int32_t)(now / DDS_NSECS_IN_SEC);
      cmd.header.stamp.nanosec = (uint32_t)(now % DDS_NSECS_IN_SEC);
      cmd.header.frame_id = "";
      cmd.u_v = 5.0;
      if (dds_write(wr, &cmd) == DDS_RETCODE_OK) published++;
    }
    dds_sleepfor(DDS_MSECS(10));
  }
  dds_publication_matched_status_t pm = {0};
  if (wr > 0) dds_get_publication_matched_status(wr, &pm);
  printf("mode=%s discovered=%d received=%ld published=%ld matched_readers=%u topics=%s\n", mode, discovered,
         received, published, (unsigned)pm.total_count, names);
  dds_delete(pp);
  return 0;
}
