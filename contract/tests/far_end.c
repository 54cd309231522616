/* A far end's side of one cycle, written against the generated header alone: reads a
 * Sensor packet the Rust side encoded, checks it as CONTRACT.md says, prints its fields,
 * and answers with a Drive packet (drive = -2 * applied_drive) for the Rust side to check.
 * Usage: far_end SENSOR_PACKET_FILE DRIVE_PACKET_FILE */
#include <stdio.h>
#include <string.h>

#include "shaketable_io.h"

static int fail(const char *what) {
    fprintf(stderr, "far_end: %s\n", what);
    return 1;
}

int main(int argc, char **argv) {
    if (argc != 3) return fail("usage: far_end SENSOR_PACKET DRIVE_PACKET");
    uint8_t buf[512];
    FILE *in = fopen(argv[1], "rb");
    if (!in) return fail("cannot open the sensor packet");
    size_t n = fread(buf, 1, sizeof buf, in);
    fclose(in);
    if (n != SHAKETABLE_IO_SENSOR_PACKET_BYTES) return fail("not a sensor packet's size");
    uint32_t crc;
    memcpy(&crc, buf + n - SHAKETABLE_IO_CRC_BYTES, sizeof crc);
    if (crc != shaketable_io_crc32(buf, n - SHAKETABLE_IO_CRC_BYTES)) return fail("CRC");
    shaketable_io_packet_header h;
    memcpy(&h, buf, sizeof h);
    if (h.magic != SHAKETABLE_IO_MAGIC) return fail("magic");
    if (h.major != SHAKETABLE_IO_MAJOR) return fail("major");
    if (h.layout != SHAKETABLE_IO_LAYOUT) return fail("layout");
    if (h.kind != SHAKETABLE_IO_KIND_SENSOR || h.payload_len != sizeof(shaketable_io_sensor)) return fail("kind");
    shaketable_io_sensor s;
    memcpy(&s, buf + SHAKETABLE_IO_HEADER_BYTES, sizeof s);
    printf("session=%llu\nsequence=%llu\necho=%llu\ncycle=%llu\nstatus=%u\n", (unsigned long long)h.session,
           (unsigned long long)h.sequence, (unsigned long long)h.echo, (unsigned long long)h.cycle, h.status);
    printf("deadline_misses=%llu\nflags=%u\n", (unsigned long long)s.deadline_misses, s.flags);
    printf("displacement_m=%.17g\nvelocity_m_s=%.17g\nacceleration_m_s2=%.17g\n", s.displacement_m, s.velocity_m_s,
           s.acceleration_m_s2);
    printf("specimen_acceleration_m_s2=%.17g\nload_pressure_pa=%.17g\nspool_a=%.17g\napplied_drive=%.17g\n",
           s.specimen_acceleration_m_s2, s.load_pressure_pa, s.spool_a, s.applied_drive);

    shaketable_io_packet_header r = {0};
    r.magic = SHAKETABLE_IO_MAGIC;
    r.major = SHAKETABLE_IO_MAJOR;
    r.minor = SHAKETABLE_IO_MINOR;
    r.layout = SHAKETABLE_IO_LAYOUT;
    r.kind = SHAKETABLE_IO_KIND_DRIVE;
    r.payload_len = sizeof(shaketable_io_drive);
    r.session = 77;
    r.sequence = 1;
    r.echo = h.sequence;
    r.cycle = h.cycle;
    r.sent_ns = 5;
    r.status = SHAKETABLE_IO_STATUS_VALVE_ENABLED;
    shaketable_io_drive d = {0};
    d.cycle = s.cycle;
    d.flags = SHAKETABLE_IO_FLAG_SAFE_STOP;
    d.drive = -2.0 * s.applied_drive;
    uint8_t out[SHAKETABLE_IO_MAX_PACKET_BYTES];
    memcpy(out, &r, sizeof r);
    memcpy(out + SHAKETABLE_IO_HEADER_BYTES, &d, sizeof d);
    size_t m = SHAKETABLE_IO_HEADER_BYTES + sizeof d;
    crc = shaketable_io_crc32(out, m);
    memcpy(out + m, &crc, sizeof crc);
    FILE *o = fopen(argv[2], "wb");
    if (!o || fwrite(out, 1, m + SHAKETABLE_IO_CRC_BYTES, o) != m + SHAKETABLE_IO_CRC_BYTES) return fail("write");
    fclose(o);
    return 0;
}
