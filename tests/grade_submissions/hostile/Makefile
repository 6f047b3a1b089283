# A student Makefile: builds ./Raytracer, as the assignment asks.
Raytracer: hostile.cpp
	g++ -std=c++17 -O1 -o Raytracer hostile.cpp
