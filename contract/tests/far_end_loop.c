/* A far end that closes the loop, written against the generated header alone (C11 and
 * POSIX sockets): it waits for the host's hello, then runs a lockstep plant — the table's
 * displacement two first-order lags of the drive in cascade, y(k+1) = y(k) + alpha (g u(k)
 * - y(k)), x(k+1) = x(k) + alpha (y(k+1) - x(k)), velocity and acceleration by differences — answering each Drive(k) with Sensor(k + 1),
 * until the host's last drive (flags STOP). It checks every packet as CONTRACT.md says and
 * prints its counters as one line: cycles, bad packets, lost and duplicated sequences.
 * Usage: far_end_loop PORT GAIN_M CUTOFF_HZ RATE_HZ */
#define _POSIX_C_SOURCE 200809L
#include <arpa/inet.h>
#include <math.h>
#include <netinet/in.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>

#include "shaketable_io.h"

static uint64_t session = 0x5eed5eed5eedULL, sequence = 0, newest = 0;

/* Sends one packet of `kind` with `payload` to `to`. */
static void send_packet(int fd, const struct sockaddr_in *to, uint16_t kind, const void *payload, size_t len,
                        uint64_t cycle) {
    shaketable_io_packet_header h = {0};
    h.magic = SHAKETABLE_IO_MAGIC;
    h.major = SHAKETABLE_IO_MAJOR;
    h.minor = SHAKETABLE_IO_MINOR;
    h.layout = SHAKETABLE_IO_LAYOUT;
    h.kind = kind;
    h.payload_len = (uint16_t)len;
    h.session = session;
    h.sequence = ++sequence;
    h.echo = newest;
    h.cycle = cycle;
    h.status = SHAKETABLE_IO_STATUS_VALVE_ENABLED;
    uint8_t out[SHAKETABLE_IO_MAX_PACKET_BYTES];
    memcpy(out, &h, sizeof h);
    memcpy(out + SHAKETABLE_IO_HEADER_BYTES, payload, len);
    size_t m = SHAKETABLE_IO_HEADER_BYTES + len;
    uint32_t crc = shaketable_io_crc32(out, m);
    memcpy(out + m, &crc, sizeof crc);
    sendto(fd, out, m + SHAKETABLE_IO_CRC_BYTES, 0, (const struct sockaddr *)to, sizeof *to);
}

/* Receives one Drive packet; 0 if the datagram is not a good one (counted by the caller). */
static int receive_drive(int fd, struct sockaddr_in *from, shaketable_io_packet_header *h, shaketable_io_drive *d) {
    uint8_t buf[2048];
    socklen_t fl = sizeof *from;
    ssize_t n = recvfrom(fd, buf, sizeof buf, 0, (struct sockaddr *)from, &fl);
    if (n != (ssize_t)SHAKETABLE_IO_DRIVE_PACKET_BYTES) return 0;
    uint32_t crc;
    memcpy(&crc, buf + n - SHAKETABLE_IO_CRC_BYTES, sizeof crc);
    if (crc != shaketable_io_crc32(buf, (size_t)n - SHAKETABLE_IO_CRC_BYTES)) return 0;
    memcpy(h, buf, sizeof *h);
    if (h->magic != SHAKETABLE_IO_MAGIC || h->major != SHAKETABLE_IO_MAJOR || h->layout != SHAKETABLE_IO_LAYOUT ||
        h->kind != SHAKETABLE_IO_KIND_DRIVE || h->payload_len != sizeof *d)
        return 0;
    memcpy(d, buf + SHAKETABLE_IO_HEADER_BYTES, sizeof *d);
    return 1;
}

int main(int argc, char **argv) {
    if (argc != 5) {
        fprintf(stderr, "usage: far_end_loop PORT GAIN_M CUTOFF_HZ RATE_HZ\n");
        return 2;
    }
    int fd = socket(AF_INET, SOCK_DGRAM, 0);
    struct sockaddr_in me = {0};
    me.sin_family = AF_INET;
    me.sin_port = htons((uint16_t)atoi(argv[1]));
    me.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (fd < 0 || bind(fd, (struct sockaddr *)&me, sizeof me) != 0) {
        perror("far_end_loop: bind");
        return 1;
    }
    socklen_t ml = sizeof me;
    getsockname(fd, (struct sockaddr *)&me, &ml);
    printf("listening udp:127.0.0.1:%u\n", ntohs(me.sin_port));
    fflush(stdout);
    const double gain = atof(argv[2]), rate = atof(argv[4]), T = 1.0 / rate;
    const double alpha = 1.0 - exp(-2.0 * 3.14159265358979323846 * atof(argv[3]) * T);

    struct sockaddr_in host, from;
    shaketable_io_packet_header h;
    shaketable_io_drive d;
    unsigned long long bad = 0, lost = 0, dup = 0;
    /* The hello: a Drive with status RESET and a drive of 0. */
    for (;;) {
        if (!receive_drive(fd, &host, &h, &d)) {
            bad++;
            continue;
        }
        if ((h.status & SHAKETABLE_IO_STATUS_RESET) && d.drive == 0.0) break;
    }
    uint64_t host_session = h.session;
    newest = h.sequence;
    double y = 0.0, x = 0.0, v = 0.0, a = 0.0, u = 0.0;
    uint64_t k = 0;
    for (;;) {
        shaketable_io_sensor s = {0};
        s.cycle = k;
        s.displacement_m = x;
        s.velocity_m_s = v;
        s.acceleration_m_s2 = a;
        s.applied_drive = u;
        send_packet(fd, &host, SHAKETABLE_IO_KIND_SENSOR, &s, sizeof s, k);
        for (;;) {
            if (!receive_drive(fd, &from, &h, &d) || from.sin_port != host.sin_port ||
                h.session != host_session) {
                bad++;
                continue;
            }
            if (h.sequence <= newest) {
                dup++;
                continue;
            }
            lost += h.sequence - newest - 1;
            newest = h.sequence;
            if (d.flags & SHAKETABLE_IO_FLAG_STOP) {
                printf("cycles=%llu bad=%llu lost=%llu duplicated=%llu\n", (unsigned long long)k, bad, lost, dup);
                return 0;
            }
            if (d.cycle == k) break;
        }
        /* The plant over [kT, (k+1)T] with the drive Drive(k). */
        u = d.drive;
        y += alpha * (gain * u - y);
        double x1 = x + alpha * (y - x);
        double v1 = (x1 - x) / T;
        a = (v1 - v) / T;
        v = v1;
        x = x1;
        k++;
    }
}
