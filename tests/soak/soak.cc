// trajpred-soak: runs the real trajpred-server as a child process under every kind of load at
// once for --duration and fails if it leaks or answers wrongly. While Predict and BatchPredict
// callers run closed loop, SceneStream streams replay the shared NGSIM chunk, short-lived clients
// connect and go, the served weights file is replaced every second (now and then by a file that
// must be refused) and SIGHUPs arrive in bursts, the server's RSS, open fds and threads are
// sampled; at the end SIGTERM must drain it to exit 0. The rules are in kUsage.
#include <signal.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/status/statusor.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "tests/harness/child_server.h"
#include "tests/soak/soak_frames.h"
#include "tests/soak/soak_growth.h"
#include "tests/soak/soak_load.h"
#include "tests/soak/soak_metrics.h"
#include "tests/soak/soak_proc_stats.h"
#include "tests/soak/soak_reloads.h"
#include "tests/soak/soak_tally.h"
#include "util/file_io.h"
#include "util/flags.h"

ABSL_FLAG(std::string, server, TRAJPRED_SERVER_BINARY,
          "the trajpred-server binary (default: the one built with this soak)");
ABSL_FLAG(std::vector<std::string>, server_args, {},
          "more flags for the server, comma-separated (e.g. --max_queued_scenes=4096)");
ABSL_FLAG(absl::Duration, duration, absl::Seconds(60), "how long the load runs, 10s-24h");
ABSL_FLAG(absl::Duration, sample_interval, absl::Seconds(2),
          "how often RSS, fds and threads are sampled, 100ms-1h; the run must hold at least 8 "
          "samples");
ABSL_FLAG(std::string, ngsim, "../shared/data/ngsim/us101-0750am-0805am-first65535.csv",
          "the NGSIM file the streams replay (relative to the working directory); when it does "
          "not exist, a synthetic road is replayed instead, and the report says so");
ABSL_FLAG(std::string, frames, "8-540",
          "A-B: the NGSIM frames replayed (where the chunk's scene "
          "is complete)");
ABSL_FLAG(int32_t, predict_callers, 4, "closed-loop Predict callers, 0-256");
ABSL_FLAG(int32_t, batch_callers, 2, "closed-loop BatchPredict callers, 0-256");
ABSL_FLAG(int32_t, batch_scenes, 32, "scenes per BatchPredict, 1-4096");
ABSL_FLAG(int32_t, streams, 4, "SceneStream streams replaying the frames in a loop, 0-64");
ABSL_FLAG(double, stream_fps, 25, "frames per second each stream sends, 0.1-1000");
ABSL_FLAG(absl::Duration, churn_interval, absl::Milliseconds(100),
          "a new short-lived client (its own connection) this often, 1ms-1h");
ABSL_FLAG(absl::Duration, replace_interval, absl::Seconds(1),
          "the served weights file is replaced this often, 10ms-1h");
ABSL_FLAG(int32_t, bad_every, 5,
          "every Nth replacement is a file the server must refuse, 0-1000000; 0: none");
ABSL_FLAG(absl::Duration, sighup_interval, absl::Seconds(2),
          "a burst of SIGHUPs this often, "
          "10ms-1h");
ABSL_FLAG(int32_t, sighup_burst, 20, "SIGHUPs per burst, 1 ms apart, 0-10000");
ABSL_FLAG(absl::Duration, reload_interval, absl::Milliseconds(100),
          "the server's --reload_interval (how often it checks the weights file)");
ABSL_FLAG(int32_t, workers, 2, "the server's --workers");
ABSL_FLAG(absl::Duration, grace_period, absl::Seconds(10),
          "the server's --grace_period; after SIGTERM it must exit 0 within this plus 5 s");
ABSL_FLAG(absl::Duration, call_timeout, absl::Seconds(30),
          "the deadline of every unary call, 1s-1h (DEADLINE_EXCEEDED fails the soak)");
ABSL_FLAG(double, rss_growth_percent, 10, "RSS growth bound, percent of the early median");
ABSL_FLAG(int32_t, rss_growth_mb, 20, "RSS growth bound in MiB, when larger than the percentage");
ABSL_FLAG(int32_t, fd_growth, 16, "open-fd growth bound");
ABSL_FLAG(int32_t, thread_growth, 8, "thread growth bound");
ABSL_FLAG(std::string, samples_csv, "",
          "write the samples here as CSV: t_s, rss_kb, fds, threads, calls, frames_answered, "
          "reloads_ok, reloads_refused, sighups");
ABSL_FLAG(std::string, work_dir, "",
          "where the served weights file and the server's log go (default: a new temporary "
          "directory, removed after a passing run)");

namespace trajpred::soak {
namespace {

constexpr char kProgram[] = "trajpred-soak";
constexpr char kUsage[] =
    "usage: trajpred-soak [flags]\n"
    "Starts trajpred-server (127.0.0.1, free ports) and, for --duration, loads it with\n"
    "closed-loop Predict and BatchPredict callers, --streams SceneStream streams replaying\n"
    "--ngsim at --stream_fps, a new short-lived client every --churn_interval (some calls\n"
    "cancelled, some streams abandoned), a replacement of the weights file every\n"
    "--replace_interval (two valid files in turn; every --bad_every-th a file that must be\n"
    "refused) and SIGHUP bursts; it samples the server's RSS, fds and threads every\n"
    "--sample_interval. Then the short-lived clients stop and SIGTERM is sent while the other\n"
    "callers and the streams go on into the drain.\n"
    "It fails (exit 1) when:\n"
    "  - a call ends with any code but OK or RESOURCE_EXHAUSTED, except UNAVAILABLE after\n"
    "    SIGTERM, CANCELLED for the calls it cancels itself, and CANCELLED after SIGTERM when the\n"
    "    server's drain log shows that every call a handler saw finished and none was cut (gRPC\n"
    "    cancels calls still arriving when the port closes; they are counted and reported);\n"
    "  - an answer comes from weights other than the two valid files;\n"
    "  - the median of the last quarter of the samples exceeds that of the second quarter (the\n"
    "    first is warm-up) by more than max(--rss_growth_percent, --rss_growth_mb) of RSS,\n"
    "    --fd_growth fds or --thread_growth threads;\n"
    "  - no valid file was loaded or no bad file refused, or more files refused than bad ones\n"
    "    written, according to the server's trajpred_model_reloads_total;\n"
    "  - the server dies, or does not exit 0 within --grace_period + 5 s of SIGTERM.\n"
    "Exit 0: passed; 2: the command line is wrong.";

// The checked command line.
struct Options {
  std::string server;
  std::vector<std::string> server_args;
  absl::Duration duration, sample_interval;
  std::string ngsim;
  int32_t first_frame = 0, last_frame = 0;
  LoadOptions load;
  ReloadOptions reloads;
  absl::Duration reload_interval, grace_period;
  int32_t workers = 2;
  GrowthBounds bounds;
  std::string samples_csv, work_dir;
};

absl::Status Range(absl::string_view flag, absl::string_view range, absl::string_view got) {
  return absl::InvalidArgumentError(absl::StrCat("--", flag, " must be ", range, ", got ", got));
}

absl::Status CheckInt(absl::string_view flag, int64_t v, int64_t lo, int64_t hi) {
  if (v >= lo && v <= hi) return absl::OkStatus();
  return Range(flag, absl::StrCat(lo, "-", hi), absl::StrCat(v));
}

absl::Status CheckDuration(absl::string_view flag, absl::Duration v, absl::Duration lo,
                           absl::Duration hi) {
  if (v >= lo && v <= hi) return absl::OkStatus();
  return Range(flag, absl::StrCat(absl::FormatDuration(lo), "-", absl::FormatDuration(hi)),
               absl::FormatDuration(v));
}

absl::StatusOr<Options> OptionsFromFlags() {
  Options o;
  o.server = absl::GetFlag(FLAGS_server);
  o.server_args = absl::GetFlag(FLAGS_server_args);
  o.duration = absl::GetFlag(FLAGS_duration);
  o.sample_interval = absl::GetFlag(FLAGS_sample_interval);
  o.ngsim = absl::GetFlag(FLAGS_ngsim);
  const std::string frames = absl::GetFlag(FLAGS_frames);
  const std::vector<std::string> ab = absl::StrSplit(frames, '-');
  if (ab.size() != 2 || !absl::SimpleAtoi(ab[0], &o.first_frame) ||
      !absl::SimpleAtoi(ab[1], &o.last_frame) || o.first_frame > o.last_frame) {
    return Range("frames", "A-B with A <= B", absl::StrCat("'", frames, "'"));
  }
  LoadOptions& l = o.load;
  l.predict_callers = absl::GetFlag(FLAGS_predict_callers);
  l.batch_callers = absl::GetFlag(FLAGS_batch_callers);
  l.batch_scenes = absl::GetFlag(FLAGS_batch_scenes);
  l.streams = absl::GetFlag(FLAGS_streams);
  l.stream_fps = absl::GetFlag(FLAGS_stream_fps);
  l.churn_interval = absl::GetFlag(FLAGS_churn_interval);
  l.call_timeout = absl::GetFlag(FLAGS_call_timeout);
  ReloadOptions& r = o.reloads;
  r.replace_interval = absl::GetFlag(FLAGS_replace_interval);
  r.bad_every = absl::GetFlag(FLAGS_bad_every);
  r.sighup_interval = absl::GetFlag(FLAGS_sighup_interval);
  r.sighup_burst = absl::GetFlag(FLAGS_sighup_burst);
  o.reload_interval = absl::GetFlag(FLAGS_reload_interval);
  o.grace_period = absl::GetFlag(FLAGS_grace_period);
  o.workers = absl::GetFlag(FLAGS_workers);
  o.bounds.rss_fraction = absl::GetFlag(FLAGS_rss_growth_percent) / 100.0;
  o.bounds.rss_kb = int64_t{absl::GetFlag(FLAGS_rss_growth_mb)} * 1024;
  o.bounds.fds = absl::GetFlag(FLAGS_fd_growth);
  o.bounds.threads = absl::GetFlag(FLAGS_thread_growth);
  o.samples_csv = absl::GetFlag(FLAGS_samples_csv);
  o.work_dir = absl::GetFlag(FLAGS_work_dir);
  const double pct = absl::GetFlag(FLAGS_rss_growth_percent);
  for (absl::Status s : {
           CheckDuration("duration", o.duration, absl::Seconds(10), absl::Hours(24)),
           CheckDuration("sample_interval", o.sample_interval, absl::Milliseconds(100),
                         absl::Hours(1)),
           CheckInt("predict_callers", l.predict_callers, 0, 256),
           CheckInt("batch_callers", l.batch_callers, 0, 256),
           CheckInt("batch_scenes", l.batch_scenes, 1, 4096),
           CheckInt("streams", l.streams, 0, 64),
           l.stream_fps >= 0.1 && l.stream_fps <= 1000
               ? absl::OkStatus()
               : Range("stream_fps", "0.1-1000", absl::StrCat(l.stream_fps)),
           CheckDuration("churn_interval", l.churn_interval, absl::Milliseconds(1), absl::Hours(1)),
           CheckDuration("call_timeout", l.call_timeout, absl::Seconds(1), absl::Hours(1)),
           CheckDuration("replace_interval", r.replace_interval, absl::Milliseconds(10),
                         absl::Hours(1)),
           CheckInt("bad_every", r.bad_every, 0, 1000000),
           CheckDuration("sighup_interval", r.sighup_interval, absl::Milliseconds(10),
                         absl::Hours(1)),
           CheckInt("sighup_burst", r.sighup_burst, 0, 10000),
           pct >= 0 && pct <= 1000 ? absl::OkStatus()
                                   : Range("rss_growth_percent", "0-1000", absl::StrCat(pct)),
           CheckInt("rss_growth_mb", absl::GetFlag(FLAGS_rss_growth_mb), 0, 1 << 20),
           CheckInt("fd_growth", o.bounds.fds, 0, 1 << 20),
           CheckInt("thread_growth", o.bounds.threads, 0, 1 << 20),
       }) {
    if (!s.ok()) return s;
  }
  if (o.duration / o.sample_interval < kMinGrowthSamples) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--duration=", absl::FormatDuration(o.duration), " holds fewer than ", kMinGrowthSamples,
        " samples of --sample_interval=", absl::FormatDuration(o.sample_interval)));
  }
  return o;
}

// One sample of the server and of the soak's progress.
struct Row {
  double t_s = 0;
  ProcStats proc;
  int64_t calls = 0;
  int64_t frames_answered = 0;
  double reloads_ok = 0, reloads_refused = 0;
  int64_t sighups = 0;
};

int64_t TotalCalls(const Tally& tally) {
  int64_t n = 0;
  for (const auto& [key, count] : tally.counts()) {
    if (key.first != "StreamScene frame" && key.first != "BatchPredict scene") n += count;
  }
  return n;
}

std::string Tail(const std::string& path, int lines) {
  absl::StatusOr<std::string> text = ReadFileBytes(path);
  if (!text.ok()) return absl::StrCat("    ", text.status().message(), "\n");
  std::vector<absl::string_view> all = absl::StrSplit(*text, '\n', absl::SkipEmpty());
  std::string out;
  for (size_t i = all.size() > static_cast<size_t>(lines) ? all.size() - lines : 0; i < all.size();
       ++i) {
    absl::StrAppend(&out, "    ", all[i], "\n");
  }
  return out;
}

std::string LoadAverage() {
  absl::StatusOr<std::string> text = ReadFileBytes("/proc/loadavg", 4096);
  if (!text.ok()) return "unknown";
  const std::vector<absl::string_view> fields = absl::StrSplit(*text, ' ');
  if (fields.size() < 3) return "unknown";
  return absl::StrCat(fields[0], " ", fields[1], " ", fields[2]);
}

int Run(int argc, char** argv) {
  const std::vector<std::string> positional = ParseFlagsOrExit(argc, argv, kProgram, kUsage);
  if (!positional.empty()) {
    return UsageError(
        kProgram, absl::StrCat("takes no positional arguments, got '", positional.front(), "'"));
  }
  absl::StatusOr<Options> options = OptionsFromFlags();
  if (!options.ok()) return UsageError(kProgram, options.status().message());
  Options& o = *options;
  auto fatal = [](absl::string_view what) {
    std::fprintf(stderr, "%s: %s\n", kProgram, std::string(what).c_str());
    return 1;
  };

  absl::StatusOr<ReplayFrames> frames = NgsimFrames(o.ngsim, o.first_frame, o.last_frame);
  if (!frames.ok() && absl::IsNotFound(frames.status())) {
    std::printf("%s is absent: the streams replay a synthetic road instead\n", o.ngsim.c_str());
    frames = SyntheticFrames(o.last_frame - o.first_frame + 1);
  }
  if (!frames.ok()) return fatal(frames.status().message());

  const bool temp_dir = o.work_dir.empty();
  const std::string dir =
      temp_dir ? (std::filesystem::temp_directory_path() / absl::StrCat("trajpred_soak_", getpid()))
                     .string()
               : o.work_dir;
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return fatal(absl::StrCat("cannot create ", dir, ": ", ec.message()));
  o.reloads.served_path = dir + "/served.safetensors";
  absl::StatusOr<std::unique_ptr<Reloads>> reloads = Reloads::Create(o.reloads);
  if (!reloads.ok()) return fatal(reloads.status().message());

  const std::string log_path = dir + "/server.log";
  std::vector<std::string> server_args = {
      "--model=cnn_lstm=" + o.reloads.served_path,
      "--address=127.0.0.1:0",
      "--metrics_address=127.0.0.1:0",
      "--reload_interval=" + absl::FormatDuration(o.reload_interval),
      "--workers=" + absl::StrCat(o.workers),
      "--grace_period=" + absl::FormatDuration(o.grace_period)};
  server_args.insert(server_args.end(), o.server_args.begin(), o.server_args.end());
  absl::StatusOr<std::unique_ptr<testing::ChildServer>> server =
      testing::ChildServer::Start({.binary = o.server,
                                   .args = server_args,
                                   .dir = dir,
                                   .log_path = log_path,
                                   .start_timeout = absl::Seconds(60)});
  if (!server.ok()) return fatal(server.status().message());
  testing::ChildServer& child = **server;
  std::printf("%s: %s (pid %d) on 127.0.0.1:%d, metrics :%d, for %s; %zu frames of %s\n", kProgram,
              o.server.c_str(), static_cast<int>(child.pid()), child.port(), child.metrics_port(),
              absl::FormatDuration(o.duration).c_str(), frames->frames.size(),
              frames->source.c_str());
  std::printf("server: %s\n", absl::StrJoin(server_args, " ").c_str());
  std::fflush(stdout);

  Tally tally;
  o.load.target = absl::StrCat("127.0.0.1:", child.port());
  o.load.frames = &*frames;
  o.load.versions = (*reloads)->valid_versions();
  Load load(o.load, &tally);
  const absl::Time start = absl::Now();
  load.Start();
  (*reloads)->Start(child.pid(), &tally);

  std::vector<Row> rows;
  std::string metrics_text;
  bool server_died = false;
  auto scrape = [&](Row* row) {
    absl::StatusOr<std::string> text = ScrapeMetrics(child.metrics_port(), absl::Seconds(10));
    if (!text.ok()) {
      tally.Fail("metrics", std::string(text.status().message()));
      return;
    }
    metrics_text = *std::move(text);
    row->reloads_ok = SumSamples(metrics_text, "trajpred_model_reloads_total", "result=\"ok\"");
    row->reloads_refused =
        SumSamples(metrics_text, "trajpred_model_reloads_total", "result=\"refused\"");
  };
  const int64_t samples = o.duration / o.sample_interval;
  for (int64_t k = 1; k <= samples; ++k) {
    absl::SleepFor(start + k * o.sample_interval - absl::Now());
    absl::StatusOr<int> exited = child.Wait(absl::ZeroDuration());
    absl::StatusOr<ProcStats> proc = ReadProcStats(child.pid());
    if (!absl::IsDeadlineExceeded(exited.status()) || !proc.ok()) {
      tally.Fail("server", exited.ok() ? absl::StrCat("exited with code ", *exited, " mid-run")
                                       : std::string(exited.status().message()));
      server_died = true;
      break;
    }
    Row row;
    row.t_s = absl::ToDoubleSeconds(absl::Now() - start);
    row.proc = *proc;
    row.calls = TotalCalls(tally);
    row.frames_answered = load.counters().frames_answered;
    row.sighups = (*reloads)->sighups_sent();
    scrape(&row);
    rows.push_back(row);
    if (k % std::max<int64_t>(1, absl::Minutes(1) / o.sample_interval) == 0) {
      std::printf(
          "[%6.0f s] RSS %.1f MiB, fds %lld, threads %lld; calls %lld, frames %lld, "
          "reloads %.0f ok / %.0f refused, load %s\n",
          row.t_s, row.proc.rss_kb / 1024.0, static_cast<long long>(row.proc.fds),
          static_cast<long long>(row.proc.threads), static_cast<long long>(row.calls),
          static_cast<long long>(row.frames_answered), row.reloads_ok, row.reloads_refused,
          LoadAverage().c_str());
      std::fflush(stdout);
    }
  }

  // The end: no more reload pressure, the last counters, then the drain under load.
  (*reloads)->Stop();
  Row last;
  if (!server_died) scrape(&last);
  const std::string load_average = LoadAverage();
  load.StopChurn();
  load.Drain();
  child.Signal(SIGTERM);
  const absl::Time sigterm = absl::Now();
  absl::StatusOr<int> exit_code = child.Wait(o.grace_period + absl::Seconds(5));
  const absl::Duration drain = absl::Now() - sigterm;
  load.Join();
  const absl::Duration ran = sigterm - start;
  if (!server_died) {
    absl::StatusOr<std::string> server_log = ReadFileBytes(log_path);
    tally.SettleDrainCancels(server_log.ok() ? *server_log : "");
    if (!exit_code.ok()) {
      tally.Fail("drain", std::string(exit_code.status().message()));
    } else if (*exit_code != 0) {
      tally.Fail("drain", absl::StrCat("the server exited with code ", *exit_code));
    }
  }

  // Reloads, from the server's own counters.
  const int64_t good = (*reloads)->good_written();
  const int64_t bad = (*reloads)->bad_written();
  if (!server_died) {
    if (last.reloads_ok < 1) tally.Fail("reload", "the server loaded no weights file");
    if (good > 0 && last.reloads_ok < 2) {
      tally.Fail("reload", absl::StrCat(good, " valid files replaced the served one, none loaded"));
    }
    if (bad > 0 && last.reloads_refused < 1) {
      tally.Fail("reload", absl::StrCat(bad, " bad files replaced the served one, none refused"));
    }
    if (last.reloads_refused > static_cast<double>(bad)) {
      tally.Fail("reload", absl::StrCat(last.reloads_refused, " files refused, but only ", bad,
                                        " bad ones written: a valid file was refused"));
    }
  }

  std::vector<ProcStats> procs;
  for (const Row& r : rows) procs.push_back(r.proc);
  absl::StatusOr<std::vector<GrowthCheck>> growth = CheckGrowth(procs, o.bounds);
  bool grew = false;
  if (!growth.ok()) {
    if (!server_died) tally.Fail("growth", std::string(growth.status().message()));
  } else {
    for (const GrowthCheck& c : *growth) grew |= !c.ok;
  }

  // The report.
  std::printf("\nran %.1f s, load average at the end %s\n", absl::ToDoubleSeconds(ran),
              load_average.c_str());
  std::printf("| calls | code | count |\n|---|---|---|\n");
  for (const auto& [key, count] : tally.counts()) {
    std::printf("| %s | %s | %lld |\n", key.first.c_str(),
                CodeName(static_cast<grpc::StatusCode>(key.second)).c_str(),
                static_cast<long long>(count));
  }
  const LoadCounters& c = load.counters();
  std::printf(
      "stream frames: %lld sent, %lld answered, %lld skipped by the server; %lld passes; "
      "%lld short-lived clients\n",
      static_cast<long long>(c.frames_sent.load()),
      static_cast<long long>(c.frames_answered.load()),
      static_cast<long long>(c.frames_skipped.load()),
      static_cast<long long>(c.stream_passes.load()),
      static_cast<long long>(c.churn_clients.load()));
  std::printf(
      "weights files written: %lld valid, %lld bad; server reloads: %.0f ok (the first "
      "load included), %.0f refused; SIGHUPs sent: %lld in %lld bursts\n",
      static_cast<long long>(good), static_cast<long long>(bad), last.reloads_ok,
      last.reloads_refused, static_cast<long long>((*reloads)->sighups_sent()),
      static_cast<long long>((*reloads)->sighup_bursts()));
  if (exit_code.ok()) {
    std::printf("drain: exit %d %.2f s after SIGTERM (grace period %s)\n", *exit_code,
                absl::ToDoubleSeconds(drain), absl::FormatDuration(o.grace_period).c_str());
  }
  if (const int64_t cancels = tally.drain_cancels(); cancels > 0) {
    std::printf(
        "drain: %lld calls ended CANCELLED as the port closed (gRPC's, before any handler)\n",
        static_cast<long long>(cancels));
  }
  if (!rows.empty()) {
    std::printf(
        "| server | first | last | max | 2nd-quarter median | last-quarter median | "
        "growth allowed | |\n|---|---|---|---|---|---|---|---|\n");
    int64_t first[3] = {rows.front().proc.rss_kb, rows.front().proc.fds, rows.front().proc.threads};
    int64_t lastv[3] = {rows.back().proc.rss_kb, rows.back().proc.fds, rows.back().proc.threads};
    int64_t max[3] = {0, 0, 0};
    for (const Row& r : rows) {
      max[0] = std::max(max[0], r.proc.rss_kb);
      max[1] = std::max(max[1], r.proc.fds);
      max[2] = std::max(max[2], r.proc.threads);
    }
    const char* names[3] = {"RSS kB", "fds", "threads"};
    for (int i = 0; i < 3; ++i) {
      std::string tail = "| | | | |";
      if (growth.ok()) {
        const GrowthCheck& g = (*growth)[i];
        tail = absl::StrCat("| ", g.early, " | ", g.late, " | ", g.allowed, " | ",
                            g.ok ? "ok" : "GREW", " |");
      }
      std::printf("| %s | %lld | %lld | %lld %s\n", names[i], static_cast<long long>(first[i]),
                  static_cast<long long>(lastv[i]), static_cast<long long>(max[i]), tail.c_str());
    }
  }
  if (!o.samples_csv.empty()) {
    std::ofstream csv(o.samples_csv);
    csv << "t_s,rss_kb,fds,threads,calls,frames_answered,reloads_ok,reloads_refused,sighups\n";
    for (const Row& r : rows) {
      csv << absl::StrCat(absl::SixDigits(r.t_s), ",", r.proc.rss_kb, ",", r.proc.fds, ",",
                          r.proc.threads, ",", r.calls, ",", r.frames_answered, ",", r.reloads_ok,
                          ",", r.reloads_refused, ",", r.sighups, "\n");
    }
    if (!csv) return fatal(absl::StrCat("cannot write --samples_csv ", o.samples_csv));
  }

  const bool failed = tally.failures() > 0 || grew;
  if (!failed) {
    std::printf("PASS\n");
    if (temp_dir) std::filesystem::remove_all(dir, ec);
    return 0;
  }
  std::printf("FAIL: %lld failed calls or checks%s\n", static_cast<long long>(tally.failures()),
              grew ? ", and the server grew beyond the bound" : "");
  for (const std::string& f : tally.kept_failures()) std::printf("  %s\n", f.c_str());
  std::printf("the server's log (kept in %s), last lines:\n%s", dir.c_str(),
              Tail(log_path, 20).c_str());
  return 1;
}

}  // namespace
}  // namespace trajpred::soak

int main(int argc, char** argv) { return trajpred::soak::Run(argc, argv); }
