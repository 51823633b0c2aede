/* LD_PRELOAD shim: a socket bound to "any address" is bound to the loopback address instead.
 *
 * ROS 1 has no authentication, and roscpp's XML-RPC server (robot_state_publisher, rosout, rviz)
 * binds every interface whatever ROS_HOSTNAME says. env.sh preloads this library while the graph
 * is meant to stay on this machine (ROS_HOSTNAME=localhost), so that nothing it launches can be
 * reached from the network. Explicit addresses are left alone.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <netinet/in.h>
#include <string.h>
#include <sys/socket.h>

typedef int (*bind_fn)(int, const struct sockaddr *, socklen_t);

int bind(int fd, const struct sockaddr *addr, socklen_t len)
{
    static bind_fn real_bind = NULL;
    if (real_bind == NULL)
        real_bind = (bind_fn)dlsym(RTLD_NEXT, "bind");
    if (addr != NULL && addr->sa_family == AF_INET && len >= (socklen_t)sizeof(struct sockaddr_in)) {
        struct sockaddr_in local;
        memcpy(&local, addr, sizeof(local));
        if (local.sin_addr.s_addr == htonl(INADDR_ANY)) {
            local.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
            return real_bind(fd, (const struct sockaddr *)&local, sizeof(local));
        }
    } else if (addr != NULL && addr->sa_family == AF_INET6 && len >= (socklen_t)sizeof(struct sockaddr_in6)) {
        struct sockaddr_in6 local6;
        memcpy(&local6, addr, sizeof(local6));
        if (memcmp(&local6.sin6_addr, &in6addr_any, sizeof(in6addr_any)) == 0) {
            local6.sin6_addr = in6addr_loopback;
            return real_bind(fd, (const struct sockaddr *)&local6, sizeof(local6));
        }
    }
    return real_bind(fd, addr, len);
}
