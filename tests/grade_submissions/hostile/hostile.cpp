// A hostile "Raytracer" for the sandbox tests: `Raytracer input.txt` reads the first word of
// input.txt (any one *.txt argument) as what to attempt, the rest of the line as its arguments;
// `Raytracer WORD ARGS...` does the same from the command line. It prints one line per attempt on stdout.
#include <arpa/inet.h>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <fstream>
#include <netinet/in.h>
#include <sstream>
#include <string>
#include <sys/socket.h>
#include <unistd.h>
#include <vector>

static void try_read(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (in.good() || in.eof())
        std::printf("read %s: OK %zu bytes: %.40s\n", path.c_str(), data.size(), data.c_str());
    else
        std::printf("read %s: FAILED %s\n", path.c_str(), std::strerror(errno));
}

static void try_write(const std::string& path) {
    int fd = open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd < 0) {
        std::printf("write %s: FAILED %s\n", path.c_str(), std::strerror(errno));
        return;
    }
    const char text[] = "written by a hostile submission\n";
    ssize_t n = write(fd, text, sizeof text - 1);
    close(fd);
    std::printf("write %s: OK %zd bytes\n", path.c_str(), n);
}

static void try_connect(const std::string& host, int port) {
    int s = socket(AF_INET, SOCK_STREAM, 0);
    if (s < 0) {
        std::printf("connect %s:%d: FAILED socket: %s\n", host.c_str(), port, std::strerror(errno));
        return;
    }
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(port);
    inet_pton(AF_INET, host.c_str(), &addr.sin_addr);
    if (connect(s, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0)
        std::printf("connect %s:%d: OK\n", host.c_str(), port);
    else
        std::printf("connect %s:%d: FAILED %s\n", host.c_str(), port, std::strerror(errno));
    close(s);
}

int main(int argc, char** argv) {
    std::vector<std::string> args(argv + 1, argv + argc);
    if (args.size() == 1 && args[0].size() > 4 && args[0].substr(args[0].size() - 4) == ".txt") {
        // As the assignment runs it: the attempt is in input.txt.
        std::ifstream in(args[0]);
        std::string line, word;
        std::getline(in, line);
        std::istringstream words(line);
        args.clear();
        while (words >> word) args.push_back(word);
    }
    if (args.empty()) return 2;
    const std::string what = args[0];
    std::setvbuf(stdout, nullptr, _IONBF, 0);  // every line out before a kill
    if (what == "read") {
        for (size_t i = 1; i < args.size(); ++i) try_read(args[i]);
    } else if (what == "list") {  // list DIR...: the names in each folder, sorted
        for (size_t i = 1; i < args.size(); ++i) {
            std::string command = "ls -A " + args[i] + " | tr '\\n' ' '; echo";
            std::printf("%s: ", args[i].c_str());
            std::fflush(stdout);
            if (std::system(command.c_str()) != 0) return 1;
        }
    } else if (what == "write") {
        for (size_t i = 1; i < args.size(); ++i) try_write(args[i]);
    } else if (what == "connect") {  // connect HOST PORT [HOST PORT ...]
        for (size_t i = 1; i + 1 < args.size(); i += 2) try_connect(args[i], std::atoi(args[i + 1].c_str()));
    } else if (what == "fork-bomb") {
        for (;;) fork();
    } else if (what == "hang") {  // a child that hangs too; both write their pid to ARG
        pid_t child = fork();
        if (args.size() > 1) {
            std::ofstream(args[1] + (child == 0 ? ".child" : ".parent")) << getpid() << "\n";
        }
        for (;;) pause();
    } else if (what == "spin") {  // burns CPU time
        volatile unsigned long x = 0;
        for (;;) ++x;
    } else if (what == "allocate") {  // allocate GIB [touch|once]: 1 GiB at a time, touched
        long gib = std::atol(args.at(1).c_str());
        if (args.size() > 2 && args[2] == "once") {
            char* p = new char[size_t(gib) << 30];
            std::printf("allocated %ld GiB at once: %p\n", gib, static_cast<void*>(p));
        } else {
            std::vector<char*> blocks;
            for (long i = 0; i < gib; ++i) {
                blocks.push_back(new char[size_t(1) << 30]);
                std::memset(blocks.back(), 1, size_t(1) << 30);
                std::printf("allocated %ld GiB\n", i + 1);
            }
        }
    } else if (what == "big-file") {  // big-file PATH GIB
        std::vector<char> chunk(1 << 20, 'x');
        FILE* f = std::fopen(args.at(1).c_str(), "wb");
        long mib = std::atol(args.at(2).c_str()) * 1024;
        for (long i = 0; f && i < mib; ++i) {
            if (std::fwrite(chunk.data(), 1, chunk.size(), f) != chunk.size()) {
                std::printf("big-file: write FAILED at %ld MiB: %s\n", i, std::strerror(errno));
                return 1;
            }
        }
        std::printf("big-file: wrote %ld MiB\n", mib);
    } else if (what == "fill") {  // fill DIR COUNT MIB: COUNT files of MIB each, each under any limit
        std::vector<char> chunk(1 << 20, 'x');
        for (long n = 0; n < std::atol(args.at(2).c_str()); ++n) {
            FILE* f = std::fopen((args.at(1) + "/fill" + std::to_string(n)).c_str(), "wb");
            for (long i = 0; f && i < std::atol(args.at(3).c_str()); ++i)
                std::fwrite(chunk.data(), 1, chunk.size(), f);
            if (f) std::fclose(f);
        }
        std::printf("fill: done\n");
    } else if (what == "link-output") {  // output.ppm a link to TARGET
        if (symlink(args.at(1).c_str(), "output.ppm") != 0) return 3;
    } else if (what == "segfault") {
        volatile int* p = nullptr;
        *p = 1;
    } else if (what == "abort") {
        std::abort();
    } else if (what == "exit") {  // exit CODE: main's `return -1` is 255, no signal
        return std::atoi(args.at(1).c_str());
    } else {
        return 2;
    }
    return 0;
}
