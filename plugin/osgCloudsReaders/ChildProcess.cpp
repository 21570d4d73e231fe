/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// A program run as a child process with its output captured: ChildProcess.h.
#include "ChildProcess.h"
#include "common/LibraryPath.h"

#include <fcntl.h>
#include <poll.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>

extern char** environ;

namespace osgClouds
{

namespace
{
const std::size_t kStderrKept = 64 * 1024;

void closeFd(int& fd)
{
    if (fd >= 0)
        ::close(fd);
    fd = -1;
}

/** Reads what fd has; false at its end (or an error). */
bool drain(int fd, std::string& into, std::size_t keepLast)
{
    char buffer[65536];
    const ssize_t n = ::read(fd, buffer, sizeof buffer);
    if (n < 0)
        return errno == EINTR || errno == EAGAIN;
    if (n == 0)
        return false;
    into.append(buffer, std::size_t(n));
    if (keepLast && into.size() > keepLast)
        into.erase(0, into.size() - keepLast);
    return true;
}
} // namespace

std::string ChildResult::describe(double timeoutSeconds) const
{
    if (!startError.empty())
        return startError;
    if (timedOut)
        return "was stopped after " + std::to_string(int(timeoutSeconds)) + " s";
    if (outputCapped)
        return "was stopped: it wrote more than the volume can hold";
    if (signal)
    {
        const char* name = ::strsignal(signal);
        return "was killed by signal " + std::to_string(signal) +
               (name ? std::string(" (") + name + ")" : std::string());
    }
    return "exited with status " + std::to_string(exitCode);
}

namespace
{
// The child's side of a run: its pid and our ends of its pipes. Destroyed on every way out, a
// throw included: a child still running is killed (with its process group) and reaped, so none
// outlives the call or is left a zombie.
struct Child
{
    pid_t pid = -1;
    int out = -1, err = -1;
    bool reaped = false;
    ~Child()
    {
        closeFd(out);
        closeFd(err);
        if (pid > 0 && !reaped)
        {
            ::kill(-pid, SIGKILL);
            int status = 0;
            while (::waitpid(pid, &status, 0) < 0 && errno == EINTR)
            {
            }
        }
    }
};
} // namespace

ChildResult runChild(const std::string& program, const std::vector<std::string>& args, std::size_t maxOutput,
                     double timeoutSeconds)
{
    ChildResult r;
    try
    {
        int outPipe[2] = {-1, -1}, errPipe[2] = {-1, -1};
        if (::pipe2(outPipe, O_CLOEXEC) != 0)
        {
            r.startError = std::string("cannot make a pipe: ") + std::strerror(errno);
            return r;
        }
        if (::pipe2(errPipe, O_CLOEXEC) != 0)
        {
            r.startError = std::string("cannot make a pipe: ") + std::strerror(errno);
            closeFd(outPipe[0]);
            closeFd(outPipe[1]);
            return r;
        }
        Child child;
        child.out = outPipe[0];
        child.err = errPipe[0];
        // The child gets stdin from /dev/null, the two pipes, and nothing else of ours: no other
        // descriptor (a hostile file may take the child over), default signal dispositions, an
        // empty signal mask, and a process group of its own (killed whole).
        posix_spawn_file_actions_t actions;
        posix_spawnattr_t attributes;
        posix_spawn_file_actions_init(&actions);
        posix_spawnattr_init(&attributes);
        int setup = posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
        setup = setup ? setup : posix_spawn_file_actions_adddup2(&actions, outPipe[1], 1);
        setup = setup ? setup : posix_spawn_file_actions_adddup2(&actions, errPipe[1], 2);
#if defined(__GLIBC__) && (__GLIBC__ > 2 || (__GLIBC__ == 2 && __GLIBC_MINOR__ >= 34))
        setup = setup ? setup : posix_spawn_file_actions_addclosefrom_np(&actions, 3);
#endif
        sigset_t none, all;
        sigemptyset(&none);
        sigfillset(&all);
        sigdelset(&all, SIGKILL);
        sigdelset(&all, SIGSTOP);
        setup = setup ? setup : posix_spawnattr_setsigmask(&attributes, &none);
        setup = setup ? setup : posix_spawnattr_setsigdefault(&attributes, &all);
        setup = setup ? setup : posix_spawnattr_setpgroup(&attributes, 0);
        setup = setup ? setup
                      : posix_spawnattr_setflags(
                            &attributes,
                            short(POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF | POSIX_SPAWN_SETPGROUP));
        std::vector<char*> argv;
        for (const std::string& a : args)
            argv.push_back(const_cast<char*>(a.c_str()));
        argv.push_back(nullptr);
        const int spawned =
            setup ? setup
                  : ::posix_spawn(&child.pid, program.c_str(), &actions, &attributes, argv.data(), environ);
        posix_spawn_file_actions_destroy(&actions);
        posix_spawnattr_destroy(&attributes);
        closeFd(outPipe[1]);
        closeFd(errPipe[1]);
        if (spawned != 0)
        {
            child.pid = -1;
            r.startError = "cannot run " + program + ": " + std::strerror(spawned);
            return r;
        }

        using Clock = std::chrono::steady_clock;
        const Clock::time_point deadline =
            Clock::now() +
            std::chrono::milliseconds(timeoutSeconds > 0.0 ? long(timeoutSeconds * 1000.0) : 0L);
        bool stop = false;
        while ((child.out >= 0 || child.err >= 0) && !stop)
        {
            pollfd fds[2];
            int count = 0;
            for (int fd : {child.out, child.err})
                if (fd >= 0)
                    fds[count++] = pollfd{fd, POLLIN, 0};
            int wait = -1;
            if (timeoutSeconds > 0.0)
            {
                const auto left =
                    std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
                if (left <= 0)
                {
                    r.timedOut = stop = true;
                    break;
                }
                wait = int(std::min<long long>(left, 1000));
            }
            const int ready = ::poll(fds, nfds_t(count), wait);
            if (ready < 0 && errno != EINTR)
                break;
            for (int i = 0; i < count && ready > 0; ++i)
            {
                if (!(fds[i].revents & (POLLIN | POLLHUP | POLLERR)))
                    continue;
                const bool isOut = fds[i].fd == child.out;
                if (!drain(fds[i].fd, isOut ? r.out : r.err, isOut ? 0 : kStderrKept))
                    closeFd(isOut ? child.out : child.err);
                if (isOut && r.out.size() > maxOutput)
                    r.outputCapped = stop = true;
            }
        }
        if (stop)
            ::kill(-child.pid, SIGKILL);
        closeFd(child.out);
        closeFd(child.err);
        // It may close its output and go on: the time limit holds until it has exited.
        int status = 0;
        for (;;)
        {
            const pid_t w = ::waitpid(child.pid, &status, timeoutSeconds > 0.0 && !stop ? WNOHANG : 0);
            if (w == child.pid)
            {
                child.reaped = true;
                break;
            }
            if (w < 0 && errno != EINTR)
            {
                // Reaped elsewhere (a host that ignores SIGCHLD): its pid may be another's now, so
                // it is neither killed nor taken as a success.
                child.reaped = true;
                r.startError = std::string("its end is unknown (waitpid: ") + std::strerror(errno) + ")";
                return r;
            }
            if (w == 0)
            {
                if (Clock::now() >= deadline)
                {
                    r.timedOut = stop = true;
                    ::kill(-child.pid, SIGKILL);
                }
                else
                    ::usleep(10000);
            }
        }
        if (WIFEXITED(status))
            r.exitCode = WEXITSTATUS(status);
        else if (WIFSIGNALED(status) && !stop)
            r.signal = WTERMSIG(status);
    }
    catch (const std::exception& e)
    {
        r.out.clear();
        r.startError = std::string("failed: ") + e.what();
    }
    return r;
}

namespace
{
void anchor() {}
} // namespace

std::string directoryOfThisLibrary()
{
    return directoryOfCodeAt(&anchor);
}

} // namespace osgClouds
