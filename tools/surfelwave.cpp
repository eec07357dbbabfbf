// The surfelwave command line: the only code that parses argv, prints, or exits.
#include <CLI/CLI.hpp>
#include <cstdio>

int main(int argc, char** argv) {
  CLI::App app{"surfelwave: compress textured surfel sets"};
  app.require_subcommand(1);
  CLI11_PARSE(app, argc, argv);
  return 0;
}
