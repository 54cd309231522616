/* The baselines of the link's round trip: a bare UDP echo (a blocking recvfrom, sendto,
 * nothing else), or with WAIT_NS given, one that waits as the far end must, to a deadline
 * (ppoll with that timeout on a non-blocking socket, then recvfrom), for the test's
 * ping-pong beside the loop over the same veth pair.
 * Usage: udp_echo IP PORT [WAIT_NS] (prints "listening PORT" once bound). */
#define _GNU_SOURCE
#include <fcntl.h>
#include <poll.h>
#include <time.h>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/socket.h>

int main(int argc, char **argv) {
    if (argc != 3 && argc != 4) return 2;
    long wait_ns = argc == 4 ? atol(argv[3]) : 0;
    int fd = socket(AF_INET, SOCK_DGRAM, 0);
    struct sockaddr_in me = {0};
    me.sin_family = AF_INET;
    me.sin_port = htons((uint16_t)atoi(argv[2]));
    if (fd < 0 || inet_pton(AF_INET, argv[1], &me.sin_addr) != 1 || bind(fd, (struct sockaddr *)&me, sizeof me)) {
        perror("udp_echo");
        return 1;
    }
    socklen_t ml = sizeof me;
    getsockname(fd, (struct sockaddr *)&me, &ml);
    printf("listening %u\n", ntohs(me.sin_port));
    fflush(stdout);
    if (wait_ns > 0) fcntl(fd, F_SETFL, O_NONBLOCK);
    unsigned char buf[2048];
    for (;;) {
        if (wait_ns > 0) {
            struct pollfd p = {fd, POLLIN, 0};
            struct timespec ts = {wait_ns / 1000000000L, wait_ns % 1000000000L};
            ppoll(&p, 1, &ts, NULL);
        }
        struct sockaddr_in from;
        socklen_t fl = sizeof from;
        ssize_t n = recvfrom(fd, buf, sizeof buf, 0, (struct sockaddr *)&from, &fl);
        if (n > 0) sendto(fd, buf, (size_t)n, 0, (struct sockaddr *)&from, fl);
    }
}
