/*
 * commands.h — the subcommands of the isect program (tools/main.c
 * dispatches `isect <command> [args]`).  Each takes the arguments after the
 * command name (argv[0] is the command name itself), prints its output,
 * and returns the process exit status (0 on success, 1 on a runtime error,
 * 2 on bad arguments).  `--help` / `-h` prints the command's usage on
 * stdout and returns 0.
 */
#ifndef ISECT_TOOL_COMMANDS_H
#define ISECT_TOOL_COMMANDS_H

int cmd_render(int argc, char **argv); /* tools/cmd_render.c */
int cmd_trace(int argc, char **argv);  /* tools/cmd_trace.c */
int cmd_bench(int argc, char **argv);  /* tools/cmd_bench.c */
int cmd_info(int argc, char **argv);   /* tools/cmd_info.c (mesh loader engineer) */

#endif
