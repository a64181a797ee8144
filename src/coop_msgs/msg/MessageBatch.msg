# Telemetry of several steps in one message, off the step path (coop_common.telemetry). Entry i is a message of
# topic topics[i], serialized (CDR, as a raw subscription receives it), in data[offsets[i]:offsets[i + 1]], published
# by the sender at publish_ns[i] (ns, its wall clock). The recorder and the live view expand a batch into the
# per-step topics, so a bag holds the same messages as without batching.
std_msgs/Header header      # stamp: the step of the first entry; frame_id empty
string[] topics
uint32[] offsets            # len(topics) + 1 byte offsets into data, non-decreasing, the last len(data)
int64[] publish_ns
uint8[] data
