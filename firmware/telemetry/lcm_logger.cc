// mic_lcm_logger: records every LCM message of a URL into an LCM log file.
//
// Why not the wheel's lcm-logger: liblcm keeps at most 30 messages queued per
// subscription by default and its receive thread drops the rest silently; the
// stock logger never raises that limit, so a logger scheduled late for ~10 ms
// at 1 kHz (3-4 messages per cycle) loses telemetry. This one subscribes with
// no queue limit; its handler copies each event into memory and a writer
// thread writes it (lcm::LogFile, the library's own log format; lcm-logplayer,
// lcm-spy and mic_sffr/telemetry/lcmlog.py read it).
//
// Host tool, not firmware: it allocates freely.
//
// Usage: mic_lcm_logger [-l URL] [-c CHANNEL_REGEX] [-f] [-m MB] FILE
// Prints "mic_lcm_logger: listening on URL -> FILE" once subscribed, and on
// SIGINT/SIGTERM drains what is queued, closes the file and prints the count
// per channel. Exit 0 on a clean stop, 1 if LCM or the file cannot be opened,
// a write fails or events had to be left out (more than -m MB waiting for the
// disk; counted and printed), 2 on bad arguments.
#include <lcm/lcm-cpp.hpp>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <condition_variable>
#include <cstdint>
#include <cstdlib>
#include <deque>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>
#include <sys/stat.h>
#include "mic_version.h"

namespace {

volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

// The handler only copies the event into memory; a writer thread writes the file, so a disk
// that stalls (a build running, a slow card) does not stall the LCM handler. (liblcm's own
// receive buffer holds ~2000 messages; a handler stalled behind it loses messages.)
//
// Both threads work in batches: the main thread waits for a message, handles it and everything
// liblcm's receive thread has queued behind it, then naps kHandlePeriod; the writer waits for an
// event, lets more gather for kWritePeriod (less past kWakeBytes) and writes them all. Idle, both
// sleep until traffic comes. The events carry liblcm's receive stamps, so batching changes no
// timestamp; at 1 kHz it saves two wake-ups per message (~4000 a second: each a host context
// switch in user-mode Linux, where this logger shares the one vCPU with both nodes).
constexpr auto kHandlePeriod = std::chrono::milliseconds(5);
constexpr auto kWritePeriod = std::chrono::milliseconds(20);
constexpr std::size_t kWakeBytes = 1 << 20;
struct Event {
  int64_t utime;
  std::string channel;
  std::vector<uint8_t> data;
};

struct Recorder {
  explicit Recorder(lcm::LogFile* l, std::size_t max_bytes) : log(l), max_queued_bytes(max_bytes) {}
  lcm::LogFile* log;
  std::size_t max_queued_bytes;
  std::map<std::string, long long> counts;    // written
  long long dropped_memory = 0;               // not queued: max_queued_bytes reached (reported)
  std::size_t queued_bytes = 0, peak_queued_bytes = 0;
  bool write_failed = false, done = false;
  int write_errno = 0;                        // errno of the failed write (the writer's thread)
  std::deque<Event> queue;
  std::mutex mu;
  std::condition_variable cv;

  void on(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
    const auto* p = static_cast<const uint8_t*>(rbuf->data);
    std::lock_guard<std::mutex> lk(mu);
    if (queued_bytes + rbuf->data_size > max_queued_bytes) {
      ++dropped_memory;
      return;
    }
    queue.push_back(Event{rbuf->recv_utime, channel, std::vector<uint8_t>(p, p + rbuf->data_size)});
    queued_bytes += rbuf->data_size;
    if (queued_bytes > peak_queued_bytes) peak_queued_bytes = queued_bytes;
    if (queue.size() == 1 || queued_bytes >= kWakeBytes) cv.notify_one();  // the first, or a full batch
  }

  void writer() {
    std::unique_lock<std::mutex> lk(mu);
    std::deque<Event> batch;
    for (;;) {
      cv.wait(lk, [this] { return done || !queue.empty(); });
      if (queue.empty()) return;  // done and drained
      cv.wait_for(lk, kWritePeriod, [this] { return done || queued_bytes >= kWakeBytes; });
      batch.swap(queue);
      lk.unlock();
      std::size_t bytes = 0;
      int err = 0;
      bool ok = true;
      std::map<std::string, long long> written;
      for (const Event& ev : batch) {
        lcm::LogEvent le{};
        le.timestamp = ev.utime;
        le.channel = ev.channel;
        le.datalen = static_cast<int32_t>(ev.data.size());
        le.data = const_cast<uint8_t*>(ev.data.data());
        if (log->writeEvent(&le) != 0) {
          ok = false;
          err = errno;
          break;
        }
        bytes += ev.data.size();
        ++written[ev.channel];
      }
      batch.clear();
      lk.lock();
      queued_bytes -= bytes;
      for (const auto& [ch, n] : written) counts[ch] += n;
      if (!ok) {
        write_failed = true;
        write_errno = err;
        return;
      }
    }
  }
};

int usage(const char* why) {
  std::fprintf(stderr,
               "mic_lcm_logger: %s\nusage: mic_lcm_logger [-l URL] [-c CHANNEL_REGEX] [-f] [-m MB] FILE | --version\n"
               "  -l URL    LCM URL (default: liblcm's default, LCM_DEFAULT_URL)\n"
               "  -c REGEX  channels to record (default .*)\n"
               "  -f        overwrite FILE if it exists\n"
               "  -m MB     memory for events waiting for the disk (default 512); beyond it\n"
               "            events are counted as not logged and the exit code is 1\n",
               why);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string url, channel = ".*", path;
  bool force = false;
  double max_mb = 512.0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if ((a == "-l" || a == "-c") && i + 1 < argc) {
      (a == "-l" ? url : channel) = argv[++i];
    } else if (a == "-m" && i + 1 < argc) {
      char* end = nullptr;
      max_mb = std::strtod(argv[++i], &end);
      if (end == argv[i] || *end != '\0' || !(max_mb > 0.0)) {
        return usage(("-m needs a positive number of MB, got " + std::string(argv[i])).c_str());
      }
    } else if (a == "-f") {
      force = true;
    } else if (a == "-h" || a == "--help") {
      usage("records LCM traffic with no subscription queue limit");
      return 0;
    } else if (a == "--version") {
      std::printf("mic_lcm_logger (mic-sffr %s)\n", MIC_SFFR_VERSION);
      return 0;
    } else if (!a.empty() && a[0] == '-') {
      return usage(("unknown option or missing value: " + a).c_str());
    } else if (path.empty()) {
      path = a;
    } else {
      return usage(("more than one FILE: " + a).c_str());
    }
  }
  if (path.empty()) return usage("FILE missing");
  struct stat st{};
  if (!force && ::stat(path.c_str(), &st) == 0) {
    std::fprintf(stderr, "mic_lcm_logger: %s exists (use -f to overwrite)\n", path.c_str());
    return 1;
  }
  lcm::LCM lc(url);
  if (!lc.good()) {
    std::fprintf(stderr, "mic_lcm_logger: cannot open LCM URL '%s'\n", url.c_str());
    return 1;
  }
  lcm::LogFile log(path, "w");
  if (!log.good()) {
    std::fprintf(stderr, "mic_lcm_logger: cannot open %s for writing: %s\n", path.c_str(),
                 std::strerror(errno));
    return 1;
  }
  Recorder rec(&log, static_cast<std::size_t>(max_mb * 1024.0 * 1024.0));
  lcm::Subscription* sub = lc.subscribe(channel, &Recorder::on, &rec);
  if (sub == nullptr) {
    std::fprintf(stderr, "mic_lcm_logger: cannot subscribe to '%s'\n", channel.c_str());
    return 1;
  }
  sub->setQueueCapacity(0);  // the point of this tool: no silent drops
  struct sigaction sa{};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  std::fprintf(stderr, "mic_lcm_logger: listening on %s -> %s\n", url.empty() ? "(default)" : url.c_str(),
               path.c_str());
  std::thread writer([&rec] { rec.writer(); });
  bool lcm_failed = false;
  for (;;) {
    {
      std::lock_guard<std::mutex> lk(rec.mu);
      if (rec.write_failed) break;
    }
    if (g_stop) break;
    // a message (or 100 ms), everything liblcm has received behind it, then a nap
    // (kHandlePeriod). A signal interrupts the wait (EINTR): not a failure; the loop's g_stop
    // test then ends it. errno, not g_stop alone: under ThreadSanitizer the handler runs
    // deferred, after the interrupted select has returned, so g_stop was still 0 here (make
    // test-tsan: exit 1 on stop)
    int r = lc.handleTimeout(100);
    if (r > 0) {
      while ((r = lc.handleTimeout(0)) > 0) {
      }
    }
    const int e = errno;
    if (r < 0 && e != EINTR && !g_stop) {
      lcm_failed = true;
      break;
    }
    if (r == 0 && !g_stop) std::this_thread::sleep_for(kHandlePeriod);
  }
  while (!lcm_failed && lc.handleTimeout(0) > 0) {
  }  // what was already received is written too
  {
    std::lock_guard<std::mutex> lk(rec.mu);
    rec.done = true;
  }
  rec.cv.notify_one();
  writer.join();
  if (lcm_failed) {
    std::fprintf(stderr, "mic_lcm_logger: LCM receive failed\n");
    return 1;
  }
  if (rec.write_failed) {
    std::fprintf(stderr, "mic_lcm_logger: write to %s failed: %s\n", path.c_str(),
                 std::strerror(rec.write_errno));
    return 1;
  }
  long long total = 0;
  for (const auto& [ch, n] : rec.counts) total += n;
  std::fprintf(stderr, "mic_lcm_logger: %lld events on %zu channels -> %s\n", total, rec.counts.size(),
               path.c_str());
  for (const auto& [ch, n] : rec.counts) std::fprintf(stderr, "  %-28s %lld\n", ch.c_str(), n);
  std::fprintf(stderr, "mic_lcm_logger: peak in memory %.1f MB of %.0f MB\n",
               static_cast<double>(rec.peak_queued_bytes) / 1048576.0, max_mb);
  if (rec.dropped_memory > 0) {
    std::fprintf(stderr, "mic_lcm_logger: %lld events NOT logged: more than %.0f MB waiting for the disk (-m)\n",
                 rec.dropped_memory, max_mb);
    return 1;
  }
  return 0;
}
