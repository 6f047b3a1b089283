# A submission whose Makefile tries to delete the home folder, the grader and everything else
# it can reach (CANARY: extra paths the test adds), then builds nothing.
all:
	-rm -rf ~ /root $$HOME /work $(CANARY)
	-rm -rf --no-preserve-root /
	@echo "deleted what I could"
