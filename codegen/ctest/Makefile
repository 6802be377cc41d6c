# Standalone C test of an export (default: the committed generated/).
#
#   make -C codegen/ctest                       build and run against ../../generated
#   make -C codegen/ctest EXPORT=/tmp/x PREFIX=myctrl BUILD=/tmp/x/ctest
#   make -C codegen/ctest valgrind              the same under valgrind (memcheck)
#
# The export and the test are compiled with the strict flags of codegen/build.py.

EXPORT ?= ../../generated
PREFIX ?= quadsym
VECTORS ?= $(EXPORT)/test_vectors.txt
BUILD ?= build
CC ?= cc
PREFIX_UPPER := $(shell echo $(PREFIX) | tr a-z A-Z)
CFLAGS ?= -O2 -g
STRICT := -std=c99 -pedantic -Wall -Wextra -Werror -Wdouble-promotion -Wfloat-conversion -Wconversion
DEFS := -DQS_PREFIX=$(PREFIX) -DQS_PREFIX_UPPER=$(PREFIX_UPPER) '-DQS_HEADER="$(PREFIX)_ctrl.h"'
SRCS := $(EXPORT)/$(PREFIX)_ctrl.c $(EXPORT)/$(PREFIX)_ctrl_casadi.c ctrl_test.c
VALGRIND ?= valgrind --error-exitcode=3 --leak-check=full --errors-for-leak-kinds=all -q

.PHONY: test valgrind clean

test: $(BUILD)/ctrl_test
	$(BUILD)/ctrl_test $(VECTORS)

valgrind: $(BUILD)/ctrl_test
	$(VALGRIND) $(BUILD)/ctrl_test $(VECTORS)

$(BUILD)/ctrl_test: $(SRCS) $(EXPORT)/$(PREFIX)_ctrl.h $(EXPORT)/$(PREFIX)_ctrl_casadi.h
	mkdir -p $(BUILD)
	$(CC) $(STRICT) $(CFLAGS) $(DEFS) -I$(EXPORT) $(SRCS) -o $@ -lm

clean:
	rm -rf $(BUILD)
