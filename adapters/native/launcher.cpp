// dynbench_launcher USAGE_JSON COMMAND [ARGS...]: the native twin of adapters/launcher.py.
//
// It runs COMMAND as a measured method: a child subreaper (orphans of the method are reaped here,
// so their CPU time counts), the tree's summed RSS sampled every 20 ms from /proc, the wall time
// from the fork to the method's exit, SIGTERM (the harness's timeout) killing the whole tree,
// and every process below it killed and reaped when the method exits. The numbers go to
// USAGE_JSON (written to a temporary file, then renamed); the exit status is the method's
// (128 + N for a method killed by signal N). The harness prefers it to the Python launcher
// because its start-up is harness time in every run: ~1 ms here, ~20 ms for an interpreter.
#include <dirent.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/signalfd.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

namespace {

constexpr int kSampleIntervalMs = 20;
constexpr double kReapDeadlineS = 5.0;

double monotonic_s() {
  timespec now{};
  clock_gettime(CLOCK_MONOTONIC, &now);
  return static_cast<double>(now.tv_sec) + 1e-9 * static_cast<double>(now.tv_nsec);
}

void sleep_ms(long ms) {
  timespec pause{ms / 1000, (ms % 1000) * 1000000L};
  while (nanosleep(&pause, &pause) != 0 && errno == EINTR) {
  }
}

// The children of every thread of `pid` (a thread's children file lists the processes it forked).
std::vector<pid_t> children_of(pid_t pid) {
  std::vector<pid_t> found;
  const std::string tasks = "/proc/" + std::to_string(pid) + "/task";
  DIR* dir = opendir(tasks.c_str());
  if (dir == nullptr) return found;
  while (const dirent* entry = readdir(dir)) {
    if (entry->d_name[0] == '.') continue;
    FILE* file = std::fopen((tasks + "/" + entry->d_name + "/children").c_str(), "r");
    if (file == nullptr) continue;
    long child = 0;
    while (std::fscanf(file, "%ld", &child) == 1) found.push_back(static_cast<pid_t>(child));
    std::fclose(file);
  }
  closedir(dir);
  return found;
}

// Every live process below this one, breadth first.
std::vector<pid_t> descendants() {
  std::vector<pid_t> out, frontier{getpid()};
  while (!frontier.empty()) {
    std::vector<pid_t> next;
    for (const pid_t pid : frontier) {
      const std::vector<pid_t> children = children_of(pid);
      next.insert(next.end(), children.begin(), children.end());
    }
    out.insert(out.end(), next.begin(), next.end());
    frontier.swap(next);
  }
  return out;
}

long long rss_bytes(pid_t pid, long long page_size) {
  FILE* file = std::fopen(("/proc/" + std::to_string(pid) + "/statm").c_str(), "r");
  if (file == nullptr) return 0;
  long long size = 0, resident = 0;
  const int read = std::fscanf(file, "%lld %lld", &size, &resident);
  std::fclose(file);
  return read == 2 ? resident * page_size : 0;
}

void kill_tree() {
  for (const pid_t pid : descendants()) kill(pid, SIGKILL);
}

// Kills whatever is left below us and reaps it, so that its CPU time lands in RUSAGE_CHILDREN.
void reap_all() {
  const double end = monotonic_s() + kReapDeadlineS;
  while (monotonic_s() < end) {
    kill_tree();
    while (true) {
      const pid_t reaped = waitpid(-1, nullptr, WNOHANG);
      if (reaped > 0) continue;
      if (reaped == 0) break;
      if (errno == EINTR) continue;
      return;  // ECHILD: nothing left
    }
    sleep_ms(5);
  }
}

struct Usage {
  double wall_s = 0;
  rusage children{};
  long long tree_peak_rss_bytes = 0;
  long long samples = 0;
  bool subreaper = false;
  bool terminated = false;
};

bool write_usage(const std::string& path, const Usage& usage) {
  const auto seconds = [](const timeval& t) { return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec); };
  const std::string temporary = path + ".tmp";
  FILE* file = std::fopen(temporary.c_str(), "w");
  if (file == nullptr) return false;
  std::fprintf(file,
               "{\"wall_s\": %.9f, \"user_s\": %.6f, \"sys_s\": %.6f, \"max_rss_kib\": %ld, "
               "\"tree_peak_rss_bytes\": %lld, \"samples\": %lld, \"subreaper\": %s, \"terminated\": %s}",
               usage.wall_s, seconds(usage.children.ru_utime), seconds(usage.children.ru_stime),
               usage.children.ru_maxrss, usage.tree_peak_rss_bytes, usage.samples,
               usage.subreaper ? "true" : "false", usage.terminated ? "true" : "false");
  const bool written = std::fclose(file) == 0;
  return written && std::rename(temporary.c_str(), path.c_str()) == 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: dynbench_launcher USAGE_JSON COMMAND [ARGS...]\n");
    return 2;
  }
  const std::string usage_path = argv[1];
  const long long page_size = sysconf(_SC_PAGESIZE);
  Usage usage;
  usage.subreaper = prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) == 0;

  // SIGTERM is read from a signalfd in the sampling loop (killing the tree walks /proc, which a
  // signal handler must not); the method gets the mask it would have had.
  sigset_t term, inherited;
  sigemptyset(&term);
  sigaddset(&term, SIGTERM);
  sigprocmask(SIG_BLOCK, &term, &inherited);
  const int term_fd = signalfd(-1, &term, SFD_NONBLOCK | SFD_CLOEXEC);
  const pid_t parent = getppid();

  const double started = monotonic_s();
  const pid_t pid = fork();
  if (pid == 0) {
    sigprocmask(SIG_SETMASK, &inherited, nullptr);
    execvp(argv[2], argv + 2);
    std::fprintf(stderr, "could not start '%s': %s\n", argv[2], std::strerror(errno));
    std::fflush(stderr);
    _exit(127);
  }
  if (pid < 0) {
    std::fprintf(stderr, "could not start '%s': fork failed: %s\n", argv[2], std::strerror(errno));
    return 127;
  }
  const int exited_fd = static_cast<int>(syscall(SYS_pidfd_open, pid, 0));

  int status = 0;
  bool waited = false;
  while (!waited) {
    // The method runs in its own session, so a killed harness (a SIGKILLed Dask worker, say)
    // would leave it running: a new parent means nobody reads our result.
    if (getppid() != parent) kill_tree();
    long long total = 0;
    for (const pid_t child : descendants()) total += rss_bytes(child, page_size);
    usage.tree_peak_rss_bytes = std::max(usage.tree_peak_rss_bytes, total);
    ++usage.samples;

    pollfd fds[2] = {{exited_fd, POLLIN, 0}, {term_fd, POLLIN, 0}};
    if (exited_fd >= 0) {
      poll(fds, 2, kSampleIntervalMs);  // wakes the moment the method exits
    } else {  // no pidfd (before Linux 5.3): poll the wait status
      poll(fds + 1, 1, kSampleIntervalMs);
      fds[0].revents = waitpid(pid, &status, WNOHANG) == pid ? POLLIN : 0;
      waited = fds[0].revents != 0;
    }
    signalfd_siginfo info;
    if (term_fd >= 0 && read(term_fd, &info, sizeof info) == static_cast<ssize_t>(sizeof info)) {
      usage.terminated = true;
      kill_tree();
    }
    if (fds[0].revents & POLLIN) break;
  }
  if (!waited) {
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
  }
  usage.wall_s = monotonic_s() - started;
  reap_all();
  getrusage(RUSAGE_CHILDREN, &usage.children);
  if (!write_usage(usage_path, usage)) {
    std::fprintf(stderr, "dynbench_launcher: cannot write %s: %s\n", usage_path.c_str(), std::strerror(errno));
  }
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return 1;
}
