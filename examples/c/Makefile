# The C examples (and the C++ ones) against the built client library:
#   cargo build --release -p hil-client && make -C examples/c [cpp]
ROOT := $(abspath ../..)
LIB := $(ROOT)/target/release
FLAGS := -O2 -ffp-contract=off -Wall -Wextra -I $(ROOT)/crates/client/include \
         -I $(ROOT)/ipc-types/include
LINK := -L $(LIB) -lhil_client -Wl,-rpath,$(LIB)

all: pd smdob

pd smdob: %: %.c $(ROOT)/crates/client/include/hil_client.h
	$(CC) -std=c11 $(FLAGS) $< $(LINK) -o $@

cpp: $(ROOT)/examples/cpp/smdob $(ROOT)/examples/cpp/fake_robot

$(ROOT)/examples/cpp/%: $(ROOT)/examples/cpp/%.cpp $(ROOT)/examples/cpp/hil_client.hpp
	$(CXX) -std=c++17 $(FLAGS) $< $(LINK) -o $@

clean:
	rm -f pd smdob $(ROOT)/examples/cpp/smdob $(ROOT)/examples/cpp/fake_robot

.PHONY: all cpp clean
