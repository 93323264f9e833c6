// treerecon view [FILES...]: the local web viewer and skeleton editor (docs/view.md).
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <thread>

#include "command.h"
#include "treerecon/core/error.h"
#include "treerecon/view/server.h"

namespace treerecon::cli {
namespace {

struct ViewArgs {
  std::vector<std::string> files;
  int port = 8421;
  bool open = false;
  std::string output_dir = ".";
  double max_upload_mb = 64;
};

// The signal handler only sets a flag (async-signal-safe); a watcher thread stops the server.
volatile std::sig_atomic_t stop_requested = 0;
extern "C" void on_signal(int) { stop_requested = 1; }

// The system browser, if there is one; the URL is printed either way.
void open_browser(const std::string& url) {
  for (const char* opener : {"xdg-open", "open"}) {
    const std::string probe = std::string("command -v ") + opener + " >/dev/null 2>&1";
    if (std::system(probe.c_str()) == 0) {
      const std::string cmd = std::string(opener) + " '" + url + "' >/dev/null 2>&1 &";
      if (std::system(cmd.c_str()) == 0) return;
    }
  }
  std::fprintf(stderr, "view: no browser found (xdg-open); open %s yourself\n", url.c_str());
}

const bool registered = register_command(
    "view", "Interactive viewer and skeleton editor in the browser, on 127.0.0.1 only (docs/view.md)",
    [](CLI::App& sub) -> CommandBody {
      auto a = std::make_shared<ViewArgs>();
      sub.add_option("FILES", a->files,
                     "Point clouds, skeletons, meshes (.glb .obj .ply), VOLUME.json, photos, masks, tables, edit scripts");
      sub.add_option("--port", a->port, "Port on 127.0.0.1 (0: any free port)")->check(CLI::Range(0, 65535))->default_val(8421);
      sub.add_flag("--open", a->open, "Open the page in the system browser");
      sub.add_option("--out", a->output_dir, "Folder for saved edits, run outputs and uploads")->default_val(".");
      sub.add_option("--max-upload", a->max_upload_mb, "Largest request body in MiB")->check(CLI::Range(0.01, 4096.0))->default_val(64);
      return [a](Context& ctx) {
        ViewServerOptions o;
        o.port = a->port;
        o.output_dir = a->output_dir;
        o.max_upload_bytes = static_cast<std::size_t>(a->max_upload_mb * 1024 * 1024);
        o.quiet = ctx.global.quiet;
        ViewServer server(a->files, o);
        server.bind();
        stop_requested = 0;
        std::signal(SIGINT, on_signal);
        std::signal(SIGTERM, on_signal);
        std::atomic<bool> finished{false};
        std::thread watcher([&] {
          while (!finished) {
            if (stop_requested) {
              server.stop();
              break;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
          }
        });
        std::printf("treerecon view: %s (%zu files; Ctrl+C to stop)\n", server.url().c_str(), server.files().size());
        if (!server.mask_photo().empty())
          std::printf("treerecon view: the mask tool opens with %s\n", server.mask_photo().c_str());
        std::fflush(stdout);
        if (a->open) open_browser(server.url());
        server.run();
        finished = true;
        watcher.join();
        server.stop();
        std::signal(SIGINT, SIG_DFL);
        std::signal(SIGTERM, SIG_DFL);
      };
    });

}  // namespace
}  // namespace treerecon::cli
