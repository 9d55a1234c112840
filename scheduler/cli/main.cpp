// The grainsweep binary: the command line (cli/cli.h) with the engine's job runner.
#include "cli/cli.h"

int main(int argc, char** argv) {
  return gs::cli::Main(argc, argv);
}
