// The flatmpc binary end to end: every subcommand of SPEC section 3 in
// --help, one-line errors with nonzero exits, and eval --config's answers.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <vector>

#include "flatmpc/index/store.hpp"
#include "store_fixture.hpp"
#include "test_support.hpp"

namespace flatmpc {
namespace {

struct CliRun {
  int exit_code = -1;
  std::string out, err;
};

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

CliRun run(const std::string& args, const std::string& stdin_text = "") {
  const auto dir =
      std::filesystem::temp_directory_path() / ("flatmpc_cli_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "in") << stdin_text;
  const std::string cmd = std::string(FLATMPC_BINARY) + " " + args + " <" + (dir / "in").string() +
                          " >" + (dir / "out").string() + " 2>" + (dir / "err").string();
  const int status = std::system(cmd.c_str());
  CliRun r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(dir / "out");
  r.err = slurp(dir / "err");
  std::filesystem::remove_all(dir);
  return r;
}

// Runs a shell command and returns its stdout.
std::string run_shell(const std::string& cmd) {
  std::string out;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return out;
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  ::pclose(p);
  return out;
}

// The TCP frames a server answered with status 0, from its /metrics at
// http (an http://HOST:PORT URL); -1 when they cannot be read.
long long tcp_frames_ok(const std::string& http) {
  const std::string metrics = run_shell("curl -s -m 5 " + http + "/metrics");
  const std::string key = "flatmpc_tcp_frames_total{status=\"0\"} ";
  const auto at = metrics.find(key);
  return at == std::string::npos ? -1 : std::atoll(metrics.c_str() + at + key.size());
}

int count_lines(const std::string& s) {
  return static_cast<int>(std::count(s.begin(), s.end(), '\n'));
}

TEST(Cli, HelpListsEverySubcommandAndTheirOptions) {
  const CliRun top = run("--help");
  EXPECT_EQ(top.exit_code, 0);
  const std::map<std::string, std::vector<std::string>> commands = {
      {"build", {"--config", "--out", "--threads"}},
      {"verify", {"--store", "--samples", "--coverage", "--json"}},
      {"info", {"--store", "--json"}},
      {"eval", {"--store", "--config", "--x", "--psi", "--mode", "--locator"}},
      {"serve", {"--store", "--http", "--tcp"}},
      {"query", {"--server", "--x", "--psi", "--file", "--json"}},
      {"sim", {"--store", "--server", "--fallback", "--x0", "--steps", "--out"}},
      {"bench", {"--store", "--queries", "--json"}},
  };
  for (const auto& [name, flags] : commands) {
    EXPECT_NE(top.out.find(name), std::string::npos) << name;
    const CliRun help = run(name + " --help");
    EXPECT_EQ(help.exit_code, 0) << name;
    for (const auto& flag : flags)
      EXPECT_NE(help.out.find(flag), std::string::npos) << name << " " << flag;
  }
}

TEST(Cli, SimRefusesBadArgumentsWithOneLine) {
  for (const char* args :
       {"sim", "sim --store a.fmpc --server tcp://127.0.0.1:1", "sim --server nowhere:1",
        "sim --store a.fmpc --x0 1,2", "sim --store a.fmpc --x0 1,2,3,4,5,nan",
        "sim --store a.fmpc --locator nope", "sim --store a.fmpc --steps 0",
        "sim --server tcp://127.0.0.1:1 --fallback embedded",
        "sim --store a.fmpc --server tcp://127.0.0.1:1 --fallback local",
        "sim --store a.fmpc --noise -1", "sim --store a.fmpc --mode fuzzy",
        "sim --server tcp://127.0.0.1:1 --locator grid", "sim --store a.fmpc --timeout 0",
        "sim --server tcp://127.0.0.1:1 --mode nearest"}) {
    const CliRun r = run(args);
    EXPECT_EQ(r.exit_code, 2) << args << ": " << r.err;
    EXPECT_EQ(count_lines(r.err), 1) << args << ": " << r.err;
  }
  const CliRun missing = run("sim --store /nonexistent.fmpc");
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("/nonexistent.fmpc"), std::string::npos) << missing.err;
  const CliRun folder = run("sim --store /nonexistent.fmpc --out /nonexistent/dir/run.csv");
  EXPECT_EQ(folder.exit_code, 1);
  EXPECT_NE(folder.err.find("/nonexistent/dir"), std::string::npos) << folder.err;
}

TEST(Cli, ServeRefusesBadStoresAndAddresses) {
  const CliRun missing = run("serve --store /nonexistent.fmpc --http 127.0.0.1:0 --tcp off");
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("/nonexistent.fmpc"), std::string::npos) << missing.err;
  EXPECT_EQ(count_lines(missing.err), 1) << missing.err;
  for (const char* args : {"serve --store x.fmpc --http nowhere", "serve --store x.fmpc --tcp :1",
                           "serve --store x.fmpc --http off --tcp off"}) {
    const CliRun r = run(args);
    EXPECT_EQ(r.exit_code, 2) << args;
    EXPECT_EQ(count_lines(r.err), 1) << args << ": " << r.err;
  }
}

// Starts `flatmpc serve` on free ports, reads its ready line, and returns
// the pid and the line; stderr (the structured log) goes to log_path.
pid_t spawn_server(const std::string& store, const std::string& log_path, std::string* line) {
  int out[2];
  if (::pipe(out) != 0) return -1;
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::dup2(out[1], 1);
    const int log = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(log, 2);
    ::close(out[0]);
    ::execl(FLATMPC_BINARY, FLATMPC_BINARY, "serve", "--store", store.c_str(), "--http",
            "127.0.0.1:0", "--tcp", "127.0.0.1:0", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::close(out[1]);
  char c;
  pollfd p{out[0], POLLIN, 0};
  while (::poll(&p, 1, 30000) > 0 && ::read(out[0], &c, 1) == 1 && c != '\n') *line += c;
  ::close(out[0]);
  return pid;
}

int wait_exit(pid_t pid, int seconds) {
  for (int i = 0; i < seconds * 100; ++i) {
    int status = 0;
    if (::waitpid(pid, &status, WNOHANG) == pid)
      return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    ::usleep(10000);
  }
  ::kill(pid, SIGKILL);
  ::waitpid(pid, nullptr, 0);
  return -2;
}

TEST(Cli, ServeAnswersReloadsOnSighupAndStopsOnSigterm) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("flatmpc_cli_serve_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::string config = slurp(testing::data_path("paper.json"));
  config.replace(config.find("\"Np\": 3"), 7, "\"Np\": 1");
  std::ofstream(dir / "np1.json") << config;
  const std::string store = (dir / "s.fmpc").string();
  const CliRun built = run("build --config " + (dir / "np1.json").string() + " --out " + store);
  ASSERT_EQ(built.exit_code, 0) << built.err;
  std::string line;
  const pid_t pid = spawn_server(store, (dir / "log").string(), &line);
  ASSERT_GT(pid, 0);
  const auto at = line.find("http://127.0.0.1:");
  ASSERT_NE(at, std::string::npos) << line;
  const std::string url = line.substr(at, line.find(',', at) - at);
  auto curl = [&](const std::string& args) { return run_shell("curl -s -m 10 " + args); };
  const std::string answer =
      curl("-X POST -d '{\"x\":[0.5,-0.3,0.2,0,0,0]}' " + url + "/v1/control");
  EXPECT_NE(answer.find("\"region\":"), std::string::npos) << answer;
  // The ground-station client: one state over HTTP and TCP, and JSON lines.
  const auto tcp_at = line.find("tcp://");
  ASSERT_NE(tcp_at, std::string::npos) << line;
  const std::string tcp_url = line.substr(tcp_at, line.find(' ', tcp_at) - tcp_at);
  const CliRun eval = run("eval --store " + store + " --x 0.5,-0.3,0.2,0,0,0");
  ASSERT_EQ(eval.exit_code, 0) << eval.out << eval.err;
  const int region = nlohmann::json::parse(eval.out)["region"];
  for (const std::string& server : {url, tcp_url}) {
    const CliRun q = run("query --server " + server + " --x 0.5,-0.3,0.2,0,0,0 --json");
    ASSERT_EQ(q.exit_code, 0) << server << ": " << q.out << q.err;
    const auto j = nlohmann::json::parse(q.out);
    EXPECT_EQ(j["region"], region) << server;
    EXPECT_EQ(j["u"]["thrust"], nlohmann::json::parse(eval.out)["u"]["thrust"]) << server;
    EXPECT_TRUE(j.contains("latency_us"));
    const CliRun human = run("query --server " + server + " --x 0.5,-0.3,0.2,0,0,0");
    EXPECT_NE(human.out.find("region " + std::to_string(region)), std::string::npos) << human.out;
    EXPECT_NE(human.out.find(" deg"), std::string::npos) << human.out;
  }
  const CliRun lines = run("query --server " + tcp_url + " - --json",
                           "{\"x\":[0,0,0,0,0,0]}\nnot json\n{\"x\":[1.5,1.5,1.5,1,1,1]}\n");
  EXPECT_EQ(lines.exit_code, 1);
  EXPECT_EQ(count_lines(lines.out), 3) << lines.out;
  const CliRun gone = run("query --server http://127.0.0.1:1 --x 0,0,0,0,0,0");
  EXPECT_EQ(gone.exit_code, 1);
  EXPECT_EQ(count_lines(gone.err), 1) << gone.err;
  // A corrupt file under the same path: SIGHUP is refused, service goes on.
  const std::string good = slurp(store);
  std::ofstream(store, std::ios::binary) << good.substr(0, good.size() / 2);
  // Waits (bounded) until the log shows an event.
  auto await_log = [&](const std::string& event) {
    for (int i = 0; i < 300; ++i) {
      if (slurp(dir / "log").find("\"event\":\"" + event + "\"") != std::string::npos) return true;
      ::usleep(50000);
    }
    return false;
  };
  ::kill(pid, SIGHUP);
  EXPECT_TRUE(await_log("reload_refused"));
  EXPECT_EQ(curl(url + "/healthz"), "{\"status\":\"ok\"}");
  std::ofstream(store, std::ios::binary) << good;
  ::kill(pid, SIGHUP);
  EXPECT_TRUE(await_log("reloaded"));
  EXPECT_NE(curl(url + "/metrics").find("flatmpc_reloads_total{result=\"ok\"} 1"),
            std::string::npos);
  ::kill(pid, SIGTERM);
  EXPECT_EQ(wait_exit(pid, 20), 0);
  std::filesystem::remove_all(dir);
}

// The CSV without its last column (lookup_ns, a time): what the flight did.
std::string flight_of(const std::string& csv) {
  std::stringstream in(csv), out;
  for (std::string line; std::getline(in, line);) out << line.substr(0, line.rfind(',')) << '\n';
  return out.str();
}

// A mission: bad files are refused with one line and exit 2 before anything
// flies; a good one is flown to every waypoint, listed in the summary, with
// the reference in the CSV; a mission too short to finish exits 1.
TEST(Cli, SimFliesAWaypointMission) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("flatmpc_cli_mission_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string store = testing::store_with_horizon(2);
  const std::string bad = (dir / "bad.json").string(), good = (dir / "square.json").string();
  for (const char* text : {"{\"waypoints\": []}", "{\"waypoints\": [{\"p\": [1, 0]}]}", "[1"}) {
    std::ofstream(bad) << text;
    const CliRun r = run("sim --store " + store + " --waypoints " + bad);
    EXPECT_EQ(r.exit_code, 2) << text;
    EXPECT_EQ(count_lines(r.err), 1) << r.err;
    EXPECT_NE(r.err.find(bad), std::string::npos) << r.err;
  }
  EXPECT_EQ(run("sim --store " + store + " --waypoints " + good).exit_code, 2);  // missing
  EXPECT_EQ(run("sim --store " + store + " --reach 0").exit_code, 2);
  std::ofstream(good) << R"({"waypoints": [{"p": [0.5, 0, 0], "hold_s": 0.5},
                                           {"p": [0.5, 0.5, 0], "hold_s": 0.5}]})";
  const std::string csv_path = (dir / "mission.csv").string();
  const CliRun flown = run("sim --store " + store + " --x0 0,0,0,0,0,0 --steps 900 --waypoints " +
                           good + " --out " + csv_path + " --json");
  ASSERT_EQ(flown.exit_code, 0) << flown.err;
  const auto summary = nlohmann::json::parse(flown.out);
  ASSERT_EQ(summary["waypoints_reached_step"].size(), 2u);
  EXPECT_LT(summary["waypoints_reached_step"][0].get<int>(),
            summary["waypoints_reached_step"][1].get<int>());
  EXPECT_TRUE(summary["inputs_in_U"].get<bool>());
  const std::string csv = slurp(csv_path);
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "step,t,x,y,z,vx,vy,vz,psi,region,v1,v2,v3,thrust,roll,pitch,lookup_ns,ref_x,ref_y,"
            "ref_z");
  const CliRun human =
      run("sim --store " + store + " --x0 0,0,0,0,0,0 --steps 900 --waypoints " + good);
  EXPECT_NE(human.out.find("waypoint 1    reached at step"), std::string::npos) << human.out;
  const CliRun short_run =
      run("sim --store " + store + " --x0 0,0,0,0,0,0 --steps 20 --waypoints " + good);
  EXPECT_EQ(short_run.exit_code, 1);
  EXPECT_NE(short_run.out.find("NOT reached"), std::string::npos) << short_run.out;
  EXPECT_NE(short_run.err.find("waypoint 0 was not reached"), std::string::npos) << short_run.err;
  std::filesystem::remove_all(dir);
}

TEST(Cli, SimFliesEmbeddedAndThroughTheServerAndFallsBack) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("flatmpc_cli_sim_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::ifstream in(testing::data_path("paper.json"));
  nlohmann::json cfg = nlohmann::json::parse(in);
  cfg["mpc"]["Np"] = 2;
  const std::string config = (dir / "np2.json").string(), store = (dir / "np2.fmpc").string();
  std::ofstream(config) << cfg.dump();
  ASSERT_EQ(run("build --config " + config + " --out " + store).exit_code, 0);

  const std::string flight = " --x0 1.2,-1.0,0.8,0,0,0 --steps 300 --yaw-rate 0.2 --mode strict";
  const CliRun embedded = run("sim --store " + store + flight + " --out " +
                              (dir / "embedded.csv").string() + " --json");
  ASSERT_EQ(embedded.exit_code, 0) << embedded.err;
  const auto summary = nlohmann::json::parse(embedded.out);
  EXPECT_EQ(summary["steps"], 300);
  EXPECT_TRUE(summary["complete"].get<bool>());
  EXPECT_TRUE(summary["inputs_in_U"].get<bool>());
  EXPECT_LT(summary["final_error"].get<double>(), 0.5);  // Np = 2 damps slowly: on its way
  const std::string csv = slurp(dir / "embedded.csv");
  EXPECT_EQ(count_lines(csv), 301);
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "step,t,x,y,z,vx,vy,vz,psi,region,v1,v2,v3,thrust,roll,pitch,lookup_ns");
  const CliRun human = run("sim --store " + store + flight);
  EXPECT_NE(human.out.find("all inside U"), std::string::npos) << human.out;

  std::string line;
  const pid_t pid = spawn_server(store, (dir / "log").string(), &line);
  ASSERT_GT(pid, 0);
  const auto http_at = line.find("http://"), tcp_at = line.find("tcp://");
  ASSERT_NE(tcp_at, std::string::npos) << line;
  const std::string http = line.substr(http_at, line.find(',', http_at) - http_at);
  const std::string tcp = line.substr(tcp_at, line.find(' ', tcp_at) - tcp_at);
  // Over either protocol the vehicle flies exactly the embedded flight.
  for (const std::string& server : {tcp, http}) {
    const std::string out = (dir / "remote.csv").string();
    const CliRun remote =
        run("sim --server " + server + " --config " + config + flight + " --out " + out);
    ASSERT_EQ(remote.exit_code, 0) << server << ": " << remote.err;
    EXPECT_EQ(flight_of(slurp(out)), flight_of(csv)) << server;
  }
  // The server goes away in mid-flight: with --fallback embedded the
  // vehicle says so once and flies on; every step is flown.
  const std::string long_flight = " --steps 100000 --json";
  const long long frames_before = tcp_frames_ok(http);
  ASSERT_GE(frames_before, 0);
  std::string sim_out = (dir / "sim_out").string(), sim_err = (dir / "sim_err").string();
  const pid_t sim = ::fork();
  if (sim == 0) {
    const std::string cmd = std::string(FLATMPC_BINARY) + " sim --server " + tcp + " --store " +
                            store + " --fallback embedded" + long_flight + " >" + sim_out + " 2>" +
                            sim_err;
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  // The server goes away once the vehicle is flying on it (a hundred steps
  // answered), not after a guessed time: bounded by 60 s.
  for (int i = 0; i < 6000 && tcp_frames_ok(http) < frames_before + 100; ++i) ::usleep(10000);
  ASSERT_GE(tcp_frames_ok(http), frames_before + 100) << "the vehicle never flew on the server";
  ::kill(pid, SIGTERM);
  EXPECT_EQ(wait_exit(pid, 20), 0);
  EXPECT_EQ(wait_exit(sim, 120), 0) << slurp(sim_err);
  const auto rescued = nlohmann::json::parse(slurp(sim_out));
  EXPECT_EQ(rescued["steps"], 100000);
  EXPECT_TRUE(rescued["fallback_step"].is_number()) << rescued.dump();
  EXPECT_EQ(count_lines(slurp(sim_err)), 1) << slurp(sim_err);
  EXPECT_NE(slurp(sim_err).find("flying on with the embedded store"), std::string::npos);

  // No server and no fallback: one line, exit 1, the steps flown kept.
  const CliRun gone =
      run("sim --server " + tcp + " --config " + config + " --out " + (dir / "gone.csv").string());
  EXPECT_EQ(gone.exit_code, 1);
  EXPECT_EQ(count_lines(gone.err), 1) << gone.err;
  EXPECT_EQ(count_lines(slurp(dir / "gone.csv")), 1);  // the header: no step was flown
  std::filesystem::remove_all(dir);
}

TEST(Cli, BadArgumentsGiveOneLineAndNonzeroExit) {
  for (const std::string& args : std::vector<std::string>{
           "eval --bogus", "frobnicate",
           "eval --config " + testing::data_path("paper.json") + " --x 1,2,3", "eval",
           "eval --config " + testing::data_path("paper.json") + " --mode fast"}) {
    const CliRun r = run(args);
    EXPECT_NE(r.exit_code, 0) << args;
    EXPECT_EQ(count_lines(r.err), 1) << args << ": " << r.err;
  }
  const CliRun missing = run("eval --config /nonexistent.json --x 0,0,0,0,0,0");
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("/nonexistent.json"), std::string::npos);
  EXPECT_EQ(count_lines(missing.err), 1);
}

TEST(Cli, EvalConfigAnswersOneStateAndJsonLines) {
  const std::string cfg = "--config " + testing::data_path("paper.json");
  const CliRun one = run("eval " + cfg + " --x 1.2,-1.0,0.8,0,0,0 --psi 0.3");
  ASSERT_EQ(one.exit_code, 0) << one.err;
  const auto j = nlohmann::json::parse(one.out);
  EXPECT_EQ(j["region"], -1);
  EXPECT_EQ(j["sequence"].size(), 3u);
  EXPECT_GT(j["u"]["thrust"].get<double>(), 0.0);

  const CliRun outside = run("eval " + cfg + " --x 2,0,0,0,0,0");
  EXPECT_EQ(outside.exit_code, 1);
  EXPECT_EQ(nlohmann::json::parse(outside.out)["error"]["code"], "outside_feasible_set");

  const CliRun lines = run("eval " + cfg, "{\"x\":[0,0,0,0,0,0]}\nbad\n{\"x\":[0.1,0,0,0,0,0]}\n");
  ASSERT_EQ(lines.exit_code, 0) << lines.err;
  EXPECT_EQ(count_lines(lines.out), 3);
}

// The paper's setup with Np = 1 (it builds in milliseconds), built once
// with `flatmpc build` for the suite: each test reads it (the damaged-store
// test damages a copy).
class CliSmallStore : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::filesystem::path(std::filesystem::temp_directory_path() /
                                     ("flatmpc_cli_store_" + std::to_string(::getpid())));
    std::filesystem::create_directories(*dir_);
    std::ifstream in(testing::data_path("paper.json"));
    nlohmann::json cfg = nlohmann::json::parse(in);
    cfg["mpc"]["Np"] = 1;
    std::ofstream(config()) << cfg.dump();
    build_ = new CliRun(run("build --config " + config() + " --out " + store() + " --threads 2"));
  }
  static void TearDownTestSuite() {
    std::filesystem::remove_all(*dir_);
    delete dir_;
    delete build_;
  }
  static const std::filesystem::path& dir() { return *dir_; }
  static std::string config() { return (*dir_ / "np1.json").string(); }
  static std::string store() { return (*dir_ / "np1.fmpc").string(); }
  static const CliRun& build() { return *build_; }
  void SetUp() override { ASSERT_EQ(build().exit_code, 0) << build().err; }

 private:
  static std::filesystem::path* dir_;
  static CliRun* build_;
};
std::filesystem::path* CliSmallStore::dir_ = nullptr;
CliRun* CliSmallStore::build_ = nullptr;

TEST_F(CliSmallStore, BuildCertifiesQuietlyAndInfoDescribesTheStore) {
  const std::string store = CliSmallStore::store();
  EXPECT_NE(build().out.find("critical regions"), std::string::npos);
  EXPECT_NE(build().out.find("coverage certified"), std::string::npos) << build().out;
  EXPECT_TRUE(build().err.empty())
      << "progress must stay off when stderr is not a terminal: " << build().err;
  const CliRun info = run("info --store " + store + " --json");
  ASSERT_EQ(info.exit_code, 0) << info.err;
  const auto j = nlohmann::json::parse(info.out);
  EXPECT_GT(j["regions"].get<int>(), 10);
  EXPECT_EQ(j["horizon"], 1);
  EXPECT_EQ(j["dimensions"]["constraints"], 20);
  EXPECT_EQ(j["S_v"]["vertices"].size(), 6u);
  EXPECT_EQ(j["store_bytes"].get<long long>(),
            static_cast<long long>(std::filesystem::file_size(store)));
}

TEST_F(CliSmallStore, VerifyFindsNoMismatchAndTheCertificateFindsAHole) {
  const std::string store = CliSmallStore::store(), config = CliSmallStore::config();
  const CliRun verify = run("verify --store " + store + " --samples 2000");
  EXPECT_EQ(verify.exit_code, 0) << verify.out << verify.err;
  EXPECT_NE(verify.out.find("0 mismatches"), std::string::npos) << verify.out;

  // The coverage certificate: clean on the built store; on the same store
  // with a region taken out it fails and prints the holes as eval input,
  // which the online QP solves.
  const CliRun cov = run("verify --store " + store + " --coverage --json");
  ASSERT_EQ(cov.exit_code, 0) << cov.out << cov.err;
  const auto c = nlohmann::json::parse(cov.out)["coverage"];
  EXPECT_GT(c["facet_points"].get<long long>(), 100);
  EXPECT_EQ(c["uncovered"].get<long long>(), 0);
  auto data = index::read_store(store);
  ASSERT_TRUE(data.ok());
  data.value().regions.erase(data.value().regions.begin() + 1);
  const std::string holed = store + ".holed";
  ASSERT_TRUE(index::write_store(holed, data.value()).ok());
  const CliRun hole = run("verify --store " + holed + " --coverage");
  EXPECT_EQ(hole.exit_code, 1) << hole.out;
  EXPECT_NE(hole.err.find("holes"), std::string::npos) << hole.err;
  std::istringstream lines(hole.out);
  std::string line, first_state;
  while (std::getline(lines, line) && first_state.empty()) {
    if (line.rfind("{\"x\":", 0) == 0) first_state = line;
  }
  ASSERT_FALSE(first_state.empty()) << hole.out;
  const CliRun solved = run("eval --config " + config, first_state + "\n");
  EXPECT_EQ(solved.exit_code, 0) << solved.err;
  EXPECT_EQ(solved.out.find("error"), std::string::npos) << solved.out;
  EXPECT_EQ(run("verify --store " + store + " --json").exit_code, 2);
  std::filesystem::remove(holed);
}

TEST_F(CliSmallStore, EvalAgreesWithTheOnlineQp) {
  const std::string store = CliSmallStore::store(), config = CliSmallStore::config();
  const CliRun ex = run("eval --store " + store + " --x 0.3,-0.2,0.1,0.1,0,0");
  const CliRun on = run("eval --config " + config + " --x 0.3,-0.2,0.1,0.1,0,0");
  ASSERT_EQ(ex.exit_code, 0) << ex.err;
  ASSERT_EQ(on.exit_code, 0) << on.err;
  const auto a = nlohmann::json::parse(ex.out), b = nlohmann::json::parse(on.out);
  EXPECT_GE(a["region"].get<int>(), 0);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(a["v"][i].get<double>(), b["v"][i].get<double>(), 1e-9);
  EXPECT_NEAR(a["cost"].get<double>(), b["cost"].get<double>(), 1e-7);
}

TEST_F(CliSmallStore, BenchJsonHasSpecSection8sLayout) {
  const std::string store = CliSmallStore::store();
  const CliRun bench = run("bench --store " + store + " --queries 300 --json");
  ASSERT_EQ(bench.exit_code, 0) << bench.err;
  const auto bj = nlohmann::json::parse(bench.out);
  for (const char* key : {"regions", "store_bytes", "queries", "cold", "trajectory", "speedup"}) {
    EXPECT_TRUE(bj.contains(key)) << key;
  }
  for (const char* m : {"linear", "first_hit", "rtree", "grid", "tree", "online_qp"}) {
    ASSERT_TRUE(bj["cold"].contains(m)) << m;
    for (const char* f : {"median_ns", "p99_ns", "max_ns"})
      EXPECT_TRUE(bj["cold"][m].contains(f)) << m << f;
  }
  EXPECT_TRUE(bj["cold"]["rtree"].contains("mean_candidates"));
  EXPECT_TRUE(bj["cold"]["rtree"].contains("memory_bytes"));
  EXPECT_TRUE(bj["trajectory"].contains("walk"));
  EXPECT_TRUE(bj["speedup"]["cold"].contains("rtree_vs_linear"));
  EXPECT_TRUE(bj["speedup"]["cold"].contains("grid_vs_linear_p99"));
  EXPECT_TRUE(bj["speedup"]["cold"].contains("grid_vs_first_hit_mean"));
  EXPECT_TRUE(bj["speedup"]["trajectory"].contains("walk_vs_online_qp"));
}

TEST_F(CliSmallStore, ExportWritesTwoCFilesAndRefusesBadArguments) {
  const std::string store = CliSmallStore::store();
  const auto dir = CliSmallStore::dir();
  const std::string cdir = (dir / "c").string();
  const CliRun exported = run("export --store " + store + " --out " + cdir);
  ASSERT_EQ(exported.exit_code, 0) << exported.err;
  int files = 0;
  for (const auto& f : std::filesystem::directory_iterator(cdir)) {
    ++files;
    EXPECT_TRUE(f.path().filename() == "flatmpc_controller.h" ||
                f.path().filename() == "flatmpc_controller.c")
        << f.path();
  }
  EXPECT_EQ(files, 2);
  EXPECT_NE(slurp(cdir + "/flatmpc_controller.h").find("typedef float fmpc_real;"),
            std::string::npos);
  // --json: the footprint, the bound (SPEC section 9) and the per-step costs
  // it counts, which scripts/embedded.sh checks on the board.
  const CliRun summary = run("export --json --store " + store + " --out " + cdir);
  ASSERT_EQ(summary.exit_code, 0) << summary.err;
  const auto sj = nlohmann::json::parse(summary.out);
  EXPECT_GT(sj["flash_bytes"].get<long long>(), 0);
  EXPECT_GT(sj["ram_bytes"].get<long long>(), 0);
  for (const char* key : {"instructions", "depth", "kkt_solves"})
    EXPECT_GT(sj["worst_case"][key].get<long long>(), 0) << key;
  // Ten steps (the loose answer's refinement since session 31, a stored
  // region's test since session 36; the segment pass until session 32),
  // then a region test by its active rows:
  // test_rows_0 to test_rows_nz (session 28), one more than the store's
  // decisions, and a steering test's part by them, steer_rows_0 to
  // steer_rows_nz (session 35).
  ASSERT_GT(sj["step_costs"].size(), 10u);
  int by_rows = 0, steer_by_rows = 0;
  for (const auto& [step, cost] : sj["step_costs"].items()) {
    EXPECT_GT(cost.get<long long>(), 0) << step;
    if (step.rfind("test_rows_", 0) == 0) {
      EXPECT_EQ(step, "test_rows_" + std::to_string(by_rows++));
    }
    if (step.rfind("steer_rows_", 0) == 0) {
      EXPECT_EQ(step, "steer_rows_" + std::to_string(steer_by_rows++));
    }
  }
  EXPECT_EQ(steer_by_rows, by_rows);
  EXPECT_EQ(sj["step_costs"].size(), 10u + by_rows + steer_by_rows);
  // Whose costs those are: the float build's, timed on the board; a double
  // export says its counts are in those units, not timed for itself.
  EXPECT_EQ(sj["worst_case"]["costs_timed_for"], "float, STM32F405 -O2");
  EXPECT_TRUE(sj["stored_regions"].is_number_unsigned());
  EXPECT_EQ(slurp(cdir + "/flatmpc_controller.h").find("this double build is not timed"),
            std::string::npos);
  const CliRun in_double =
      run("export --json --precision double --store " + store + " --out " + cdir);
  ASSERT_EQ(in_double.exit_code, 0) << in_double.err;
  EXPECT_EQ(nlohmann::json::parse(in_double.out)["worst_case"]["costs_timed_for"],
            "float, STM32F405 -O2");
  EXPECT_NE(slurp(cdir + "/flatmpc_controller.h").find("this double build is not timed"),
            std::string::npos);
  // The bound is the loop limits' or the allowance a query is given, the
  // less; an allowance below what every query pays is refused.
  EXPECT_LE(sj["worst_case"]["instructions"].get<long long>(),
            sj["worst_case"]["by_limits"].get<long long>());
  const CliRun allowed =
      run("export --json --max-instructions 100000 --store " + store + " --out " + cdir);
  ASSERT_EQ(allowed.exit_code, 0) << allowed.err;
  const auto aj = nlohmann::json::parse(allowed.out);
  EXPECT_EQ(aj["worst_case"]["instructions"].get<long long>(), 100000);
  EXPECT_EQ(aj["worst_case"]["by_limits"], sj["worst_case"]["by_limits"]);
  EXPECT_NE(slurp(cdir + "/flatmpc_controller.h").find("#define FMPC_MAX_INSTRUCTIONS 100000\n"),
            std::string::npos);
  const CliRun unlimited =
      run("export --json --max-instructions 0 --store " + store + " --out " + cdir);
  ASSERT_EQ(unlimited.exit_code, 0) << unlimited.err;
  const auto uj = nlohmann::json::parse(unlimited.out);
  EXPECT_EQ(uj["worst_case"]["instructions"], uj["worst_case"]["by_limits"]);
  const CliRun tiny = run("export --max-instructions 10 --store " + store + " --out " + cdir);
  EXPECT_EQ(tiny.exit_code, 1);
  EXPECT_EQ(count_lines(tiny.err), 1) << tiny.err;
  const CliRun negative = run("export --max-instructions -1 --store " + store + " --out " + cdir);
  EXPECT_EQ(negative.exit_code, 2);
  const CliRun badprec = run("export --store " + store + " --out " + cdir + " --precision half");
  EXPECT_EQ(badprec.exit_code, 2);
  const CliRun nostore = run("export --store " + (dir / "none.fmpc").string() + " --out " + cdir);
  EXPECT_EQ(nostore.exit_code, 1);
  EXPECT_EQ(count_lines(nostore.err), 1) << nostore.err;
}

TEST_F(CliSmallStore, ADamagedStoreIsRefusedInOneLine) {
  const std::string store = (dir() / "damaged.fmpc").string();
  std::filesystem::copy_file(CliSmallStore::store(), store,
                             std::filesystem::copy_options::overwrite_existing);
  {
    std::fstream f(store, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(100);
    f.put('\x7f');
  }
  const CliRun bad = run("info --store " + store);
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_EQ(count_lines(bad.err), 1) << bad.err;
  EXPECT_NE(bad.err.find("checksum"), std::string::npos) << bad.err;
}

}  // namespace
}  // namespace flatmpc

namespace flatmpc {
namespace {

// The peers' own test problems (SPEC section 13) as configs under data/,
// through the binary: build (certified), info --json, verify against the
// online QP and by coverage, eval --theta against eval --config.
struct PeerProblem {
  const char* config;
  int regions;  // what the peer's test suite asserts (-1: no published count)
  const char* theta;
};

class PeerProblems : public ::testing::TestWithParam<PeerProblem> {};

TEST_P(PeerProblems, BuildCertifiedWithThePeersRegionCount) {
  const PeerProblem& p = GetParam();
  const auto store = std::filesystem::temp_directory_path() /
                     ("flatmpc_peer_" + std::to_string(::getpid()) + ".fmpc");
  const std::string config = std::string(FLATMPC_DATA_DIR) + "/" + p.config;
  const CliRun built = run("build --config " + config + " --out " + store.string());
  ASSERT_EQ(built.exit_code, 0) << built.err;
  EXPECT_NE(built.out.find("coverage certified"), std::string::npos) << built.out;
  const CliRun info = run("info --json --store " + store.string());
  ASSERT_EQ(info.exit_code, 0) << info.err;
  const auto j = nlohmann::json::parse(info.out);
  if (p.regions > 0) {
    EXPECT_EQ(j["regions"].get<int>(), p.regions);
  }
  EXPECT_EQ(j["format_version"].get<int>(), 2);
  const CliRun verified = run("verify --samples 3000 --store " + store.string());
  EXPECT_EQ(verified.exit_code, 0) << verified.out << verified.err;
  EXPECT_NE(verified.out.find(" 0 mismatches"), std::string::npos) << verified.out;
  const CliRun covered = run("verify --coverage --json --store " + store.string());
  EXPECT_EQ(covered.exit_code, 0) << covered.err;
  EXPECT_EQ(nlohmann::json::parse(covered.out)["coverage"]["uncovered"].get<int>(), 0);
  const CliRun stored = run("eval --store " + store.string() + " --theta " + p.theta);
  const CliRun online = run("eval --config " + config + " --theta " + p.theta);
  ASSERT_EQ(stored.exit_code, 0) << stored.out << stored.err;
  ASSERT_EQ(online.exit_code, 0) << online.out << online.err;
  const auto a = nlohmann::json::parse(stored.out), b = nlohmann::json::parse(online.out);
  EXPECT_GE(a["region"].get<int>(), 0);
  EXPECT_EQ(b["region"].get<int>(), -1);
  ASSERT_EQ(a["z"].size(), b["z"].size());
  for (std::size_t i = 0; i < a["z"].size(); ++i) {
    EXPECT_NEAR(a["z"][i].get<double>(), b["z"][i].get<double>(),
                1e-9 * std::max(1.0, std::abs(b["z"][i].get<double>())));
  }
  EXPECT_NEAR(a["cost"].get<double>(), b["cost"].get<double>(),
              1e-9 * std::max(1.0, std::abs(b["cost"].get<double>())));
  const CliRun bench = run("bench --json --queries 100 --store " + store.string());
  ASSERT_EQ(bench.exit_code, 0) << bench.err;
  const auto bj = nlohmann::json::parse(bench.out);
  for (const char* method : {"walk", "rtree", "linear", "online_qp"}) {
    EXPECT_GT(bj["cold"][method]["median_ns"].get<double>(), 0.0) << method;
    EXPECT_TRUE(bj["per_region"].contains(method)) << method;
  }
  EXPECT_GE(bj["cold"]["rtree"]["mean_candidates"].get<double>(), 1.0);
  const std::string c_dir = store.string() + ".c";
  const CliRun exported = run("export --json --store " + store.string() + " --out " + c_dir);
  ASSERT_EQ(exported.exit_code, 0) << exported.err;
  EXPECT_GT(nlohmann::json::parse(exported.out)["worst_case"]["half_spaces"].get<long long>(), 0);
  EXPECT_TRUE(std::filesystem::exists(c_dir + "/flatmpc_controller.c"));
  // fmpc_solve's cost is fixed by its half-spaces: no allowance to give.
  const CliRun allowance =
      run("export --max-instructions 100000 --store " + store.string() + " --out " + c_dir);
  EXPECT_EQ(allowance.exit_code, 1);
  EXPECT_EQ(count_lines(allowance.err), 1) << allowance.err;
  std::filesystem::remove_all(c_dir);
  std::filesystem::remove(store);
}

INSTANTIATE_TEST_SUITE_P(Configs, PeerProblems,
                         ::testing::Values(PeerProblem{"mpt3_scalar.json", 5, "2.5"},
                                           PeerProblem{"pdaqp_facet_to_facet.json", 12, "0.3,-0.7"},
                                           PeerProblem{"ppopt_factory.json", 4, "300,500"},
                                           PeerProblem{"double_integrator.json", -1, "-2,1.5"}),
                         [](const ::testing::TestParamInfo<PeerProblem>& info) {
                           std::string name = info.param.config;
                           return name.substr(0, name.find('.'));
                         });

TEST(GeneralProblems, BadInputGetsOneLineAndExit2NothingWritten) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("flatmpc_general_bad_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir / name) << text;
    return (dir / name).string();
  };
  const std::string indefinite =
      write("indefinite.json",
            R"({"problem": "mpqp", "mpqp": {"H": [[1, 0], [0, -1]], "f": [0, 0], "F": [[0], [0]],
          "A": [[1, 0]], "b": [1], "B": [[0]], "thmin": [-1], "thmax": [1]}})");
  const std::string out = (dir / "out.fmpc").string();
  CliRun r = run("build --config " + indefinite + " --out " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(count_lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("mpqp.H: must be positive definite"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out));
  const std::string shapes = write(
      "shapes.json",
      R"({"problem": "lti", "lti": {"A": [[1, 1], [0, 1]], "B": [[1], [0.5], [2]], "Q": [1, 1],
          "R": [1], "N": 3, "xmin": [-1, -1], "xmax": [1, 1], "umin": [-1], "umax": [1]}})");
  r = run("build --config " + shapes + " --out " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("lti.B: must have 2 rows"), std::string::npos) << r.err;
  const std::string kind = write("kind.json", R"({"problem": "nmpc"})");
  r = run("build --config " + kind + " --out " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("problem: must be \"mpqp\" or \"lti\""), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out));
  // Well formed, but z <= -1 and z >= 1: no parameter is feasible.
  const std::string infeasible =
      write("infeasible.json",
            R"({"problem": "mpqp", "mpqp": {"H": [[1]], "f": [0], "F": [[0]],
          "A": [[1], [-1]], "b": [-1, -1], "B": [[0], [0]], "thmin": [-1], "thmax": [1]}})");
  r = run("build --config " + infeasible + " --out " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(count_lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("infeasible at every parameter"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace flatmpc
