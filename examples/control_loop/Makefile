# Builds the example against the generated library through its Makefile include.
include ../../generated/an_hollerbach_2r/an_hollerbach_2r.mk

CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror
CFLAGS += $(AN_HOLLERBACH_2R_INCLUDE)
LDLIBS += $(AN_HOLLERBACH_2R_LDLIBS)
BUILD ?= build

$(BUILD)/control_loop: main.c $(AN_HOLLERBACH_2R_SOURCES) | $(BUILD)
	$(CC) $(CFLAGS) -o $@ $^ $(LDLIBS)

$(BUILD):
	mkdir -p $@

clean:
	rm -rf $(BUILD)
.PHONY: clean
