# Builds the example against a generated library through its Makefile include:
#   make ARM_DIR=path/to/generated/folder   (absolute, or relative to this folder)
# The folder's <name>.mk gives the sources and include path; hybridgen_arm.h in it the names.
# GAINS=path/to/gains.h (hybridgen tune's; absolute, or relative to this folder): main.c takes
# the file's gains instead of its own. A change of ARM_DIR, GAINS or CFLAGS rebuilds what they
# change (BUILD/*.flags record them).
ARM_DIR ?= ../../generated/an_hollerbach_2r
ARM_MK := $(wildcard $(ARM_DIR)/*.mk)
ifneq ($(words $(ARM_MK)),1)
$(error ARM_DIR=$(ARM_DIR) is not a generated folder (no single <name>.mk in it): make one with hybridgen codegen ARM --out KIT, then make ARM_DIR=/absolute/path/to/KIT)
endif
ARM_NAME := $(basename $(notdir $(ARM_MK)))
ARM := $(shell echo '$(ARM_NAME)' | tr a-z A-Z)
include $(ARM_MK)
ifdef GAINS
ifeq ($(wildcard $(GAINS)),)
$(error GAINS=$(GAINS) is not a file)
endif
GAINS_FLAGS := -DHG_TUNED_GAINS_FILE='"$(abspath $(GAINS))"'
endif

CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror
BUILD ?= build

# make rebuilds by time stamps, which a changed flag does not touch: BUILD/*.flags hold the
# settings each object was built with and are rewritten (so newer than it) only when they change.
quote = $(subst ','"'"',$(1))
record = $(shell mkdir -p $(BUILD) && printf '%s\n' '$(call quote,$(2))' | cmp -s - $(1) \
  || printf '%s\n' '$(call quote,$(2))' > $(1))
ifneq ($(MAKECMDGOALS),clean)
$(call record,$(BUILD)/library.flags,$(abspath $(ARM_DIR)) $(CC) $(CFLAGS))
$(call record,$(BUILD)/main.flags,$(abspath $(ARM_DIR)) $(CC) $(CFLAGS) $(GAINS_FLAGS))
endif

$(BUILD)/control_loop: $(BUILD)/main.o $(BUILD)/$(ARM_NAME).o
	$(CC) -o $@ $^ $($(ARM)_LDLIBS)

$(BUILD)/main.o: main.c $(ARM_DIR)/hybridgen_arm.h $(GAINS) $(BUILD)/main.flags | $(BUILD)
	$(CC) $(CFLAGS) $($(ARM)_INCLUDE) $(GAINS_FLAGS) -c -o $@ $<

# The library with its own optimization flags, as the include sets them.
$(BUILD)/$(ARM_NAME).o: $($(ARM)_SOURCES) $(BUILD)/library.flags | $(BUILD)
	$(CC) $(CFLAGS) $($(ARM)_OPTFLAGS) $($(ARM)_INCLUDE) -c -o $@ $<

$(BUILD):
	mkdir -p $@

clean:
	rm -rf $(BUILD)
.PHONY: clean
