#include "ppm.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

std::string write_ppm_atomic(const std::string& path, int width, int height, const std::vector<uint8_t>& rgb) {
    const size_t slash = path.rfind('/');
    const std::string folder = slash == std::string::npos ? "" : path.substr(0, slash + 1);
    const std::string name = slash == std::string::npos ? path : path.substr(slash + 1);
    std::string tmp = folder + "." + name + ".XXXXXX";
    std::vector<char> buf(tmp.begin(), tmp.end());
    buf.push_back('\0');
    const int fd = mkstemp(buf.data());
    if (fd < 0) return std::strerror(errno);
    tmp = buf.data();
    auto fail = [&](int err) {
        ::close(fd);
        ::unlink(tmp.c_str());
        return std::string(std::strerror(err));
    };
    const std::string header = "P6\n" + std::to_string(width) + " " + std::to_string(height) + "\n255\n";
    auto write_all = [&](const void* data, size_t size) {
        const char* p = static_cast<const char*>(data);
        while (size) {
            const ssize_t n = ::write(fd, p, size);
            if (n < 0) {
                if (errno == EINTR) continue;
                return false;
            }
            p += n;
            size -= size_t(n);
        }
        return true;
    };
    if (!write_all(header.data(), header.size()) || !write_all(rgb.data(), rgb.size())) return fail(errno);
    // mkstemp makes the file 0600; give it the mode an ordinary new file would get.
    const mode_t mask = ::umask(0);
    ::umask(mask);
    if (::fchmod(fd, 0666 & ~mask) != 0) return fail(errno);
    if (::close(fd) != 0) {
        const int err = errno;
        ::unlink(tmp.c_str());
        return std::strerror(err);
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0) {
        const int err = errno;
        ::unlink(tmp.c_str());
        return std::strerror(err);
    }
    return "";
}
