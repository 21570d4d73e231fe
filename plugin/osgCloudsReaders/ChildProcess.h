// A program run as a child process with its output captured (private to the readers): how the
// OpenVDB reader keeps OpenVDB out of the host's process (VdbGrid.h).
#ifndef OSGCLOUDS_CHILDPROCESS_H
#define OSGCLOUDS_CHILDPROCESS_H

#include <cstddef>
#include <string>
#include <vector>

namespace osgClouds
{

struct ChildResult
{
    /** Empty when the program ran and was reaped, otherwise why it could not be run (or its end
     *  is unknown). */
    std::string startError;
    /** Its exit status when it exited, or the signal that ended it (0 when none). */
    int exitCode = -1;
    int signal = 0;
    /** Stopped by us: it ran longer than the time allowed, or wrote more than allowed. */
    bool timedOut = false;
    bool outputCapped = false;
    /** What it wrote on stdout, and the last part of what it wrote on stderr. */
    std::string out;
    std::string err;

    /** Exited with status 0, not stopped. */
    bool succeeded() const
    {
        return startError.empty() && !timedOut && !outputCapped && signal == 0 && exitCode == 0;
    }
    /** How it ended, for an error message ("exited with status 1", "was killed by signal 11
     *  (Segmentation fault)", "was stopped after 600 s"...). */
    std::string describe(double timeoutSeconds) const;
};

/** Runs program with args (argv[0] is the program) and stdin from /dev/null, in its own process;
 *  collects stdout up to maxOutput bytes and the last 64 kB of stderr, and kills it (SIGKILL)
 *  when it passes maxOutput or runs longer than timeoutSeconds (0: no limit). Never throws. */
ChildResult runChild(const std::string& program, const std::vector<std::string>& args, std::size_t maxOutput,
                     double timeoutSeconds);

/** The directory holding the shared object (or program) that contains this function. */
std::string directoryOfThisLibrary();

} // namespace osgClouds

#endif
